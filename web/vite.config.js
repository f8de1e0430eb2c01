// Builds the review player into the diviseme package (plugin/web/player), where `diviseme web` copies it from.
import { fileURLToPath } from "node:url";
import { defineConfig } from "vite";

export default defineConfig({
  base: "./",
  build: {
    outDir: fileURLToPath(new URL("../plugin/web/player", import.meta.url)),
    emptyOutDir: true,
    chunkSizeWarningLimit: 1200,
    assetsInlineLimit: 0,
  },
});

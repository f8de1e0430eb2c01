// Drive the review page in Chromium (playwright-core): run a plan of steps, print their results as JSON.
// usage: node tools/drive.mjs URL PLAN.json   (PLAN: [{"do": "seek", "frame": 3}, ...])
import { mkdtemp, readFile, rm } from "node:fs/promises";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { chromium } from "playwright-core";

const [url, planFile] = process.argv.slice(2);
if (!url || !planFile) {
  console.error("usage: node tools/drive.mjs URL PLAN.json");
  process.exit(2);
}
const plan = JSON.parse(await readFile(planFile, "utf8"));
const executablePath = process.env.DIVISEME_CHROMIUM || "/usr/bin/chromium";
const profile = await mkdtemp(join(tmpdir(), "diviseme-chromium-"));
const args = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
  "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
  "--autoplay-policy=no-user-gesture-required"];
if (process.env.DIVISEME_FAKE_MICROPHONE) {  // a WAV as the microphone, allowed without asking
  args.push("--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
    `--use-file-for-fake-audio-capture=${process.env.DIVISEME_FAKE_MICROPHONE}`);
}
const context = await chromium.launchPersistentContext(profile, {
  executablePath, args, headless: true, viewport: { width: 960, height: 900 },
});
const results = [];
const console_lines = [];
try {
  const page = context.pages()[0] || (await context.newPage());
  page.on("console", (m) => console_lines.push(`${m.type()}: ${m.text()}`));
  page.on("pageerror", (e) => console_lines.push(`pageerror: ${e.message}`));
  await page.goto(url, { waitUntil: "load" });
  // software WebGL on a busy machine can hold the page for many seconds while it compiles
  await page.waitForFunction(() => window.diviseme && window.diviseme.ready, null, { timeout: 90000 });
  await page.evaluate(() => window.diviseme.ready);
  const frameState = () => page.evaluate(() => ({
    frame: window.diviseme.frame, audioTime: window.diviseme.audioTime(),
    frameOfAudio: window.diviseme.frameOfAudio(), mode: window.diviseme.mode,
    liveFrames: window.diviseme.liveFrames, lastShown: window.diviseme.lastShown || null, shown: document.getElementById("frame").textContent,
    phoneme: document.getElementById("phoneme").textContent,
  }));
  for (const step of plan) {
    if (step.do === "seek") {
      // the state in the same task as the seek, then after the next frame is drawn
      const now = await page.evaluate((f) => {
        window.diviseme.seek(f);
        return { frame: window.diviseme.frame, audioTime: window.diviseme.audioTime() };
      }, step.frame);
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => r())));
      results.push({ ...(await frameState()), atSeek: now });
    } else if (step.do === "influences") {
      results.push(await page.evaluate(() => window.diviseme.influences()));
    } else if (step.do === "project") {
      results.push(await page.evaluate((p) => window.diviseme.project(...p), step.point));
    } else if (step.do === "screenshot") {
      await page.locator(step.selector || "#picture").screenshot({ path: step.path });
      results.push({ path: step.path });
    } else if (step.do === "page") {
      await page.screenshot({ path: step.path, fullPage: true });
      results.push({ path: step.path });
    } else if (step.do === "play") {
      await page.evaluate(() => window.diviseme.play());
      results.push(await frameState());
    } else if (step.do === "pause") {
      await page.evaluate(() => window.diviseme.pause());
      results.push(await frameState());
    } else if (step.do === "wait") {
      await page.waitForTimeout(step.ms);
      results.push(await frameState());
    } else if (step.do === "timeline") {
      results.push(await page.evaluate(() => window.diviseme.timeline()));
    } else if (step.do === "hover") {
      results.push(await page.evaluate((f) => window.diviseme.hover(f), step.frame));
    } else if (step.do === "notices") {
      results.push(await page.evaluate(() => ({ notices: window.diviseme.notices(),
        lines: [...document.querySelectorAll("#notice p")].map((p) => p.textContent),
        visible: !document.getElementById("notice").hidden })));
    } else if (step.do === "state") {
      results.push(await frameState());
    } else if (step.do === "live") {
      await page.fill("#live-url", step.url);
      await page.fill("#live-text", step.text || "");
      await page.click("#live-connect");
      // every frame of the utterance received and its last one shown
      await page.waitForFunction(() => {
        const c = window.diviseme.liveCounts();
        return c && c.ended > 0 && c.queued === 0;
      }, null, { timeout: step.timeout || 10000 });
      const live = await page.evaluate(() => ({ lastLive: window.diviseme.lastLive, counts: window.diviseme.liveCounts(), log: window.diviseme.liveLog,
        influences: window.diviseme.influences(), bones: window.diviseme.bones(), status: document.getElementById("live-status").textContent }));
      results.push({ ...(await frameState()), ...live });
    } else if (step.do === "microphone") {
      await page.fill("#live-url", step.url);
      await page.click("#live-mic");
      // frames of what the microphone hears, shown as they come
      await page.waitForFunction((n) => {
        const c = window.diviseme.liveCounts();
        return c && c.received >= n && c.shown >= 3;
      }, step.frames, { timeout: step.timeout || 20000 });
      const live = await page.evaluate(() => ({ lastLive: window.diviseme.lastLive, counts: window.diviseme.liveCounts(), log: window.diviseme.liveLog,
        influences: window.diviseme.influences(), status: document.getElementById("live-status").textContent }));
      results.push({ ...(await frameState()), ...live });
    } else {
      throw new Error(`unknown step ${JSON.stringify(step)}`);
    }
  }
  console.log(JSON.stringify({ results, console: console_lines }));
} catch (error) {
  console.log(JSON.stringify({ error: String(error && error.stack || error), results, console: console_lines }));
  process.exitCode = 1;
} finally {
  await context.close();
  await rm(profile, { recursive: true, force: true });
}

"""The sample-head factory and head importers (CANDIDE-3): geometry, parts, shapes, textures, the asset stage."""

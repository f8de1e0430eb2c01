"""Measuring the mouth of a posed head: UsdSkel posing in numpy, lip aperture, width and protrusion, plots."""

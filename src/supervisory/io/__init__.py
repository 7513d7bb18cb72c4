"""Files and pictures: scenario files, generic plots."""

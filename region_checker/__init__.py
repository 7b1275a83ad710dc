"""region_checker: sound claims about regions and vector fields over boxes."""

"""fgs.objects: the demo-object catalogue, fetching, the generated milk box, and file loading."""

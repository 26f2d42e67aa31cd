"""``fgs batch``: the whole pipeline over many objects, as Dask tasks."""

"""Packaged data files of grasp (the object catalog, objects.json)."""

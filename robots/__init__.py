"""The thesis arms as URDF files, installed as the package data ``replearn.robots``."""

"""datagen: articulated assets -> multi-view renders -> sharded HDF5."""
__version__ = "0.2.0"

"""edgesched: edge scheduler for multi-UAV-assisted IoV."""
__version__ = "0.1.0"

"""ppf_tma: robust bearings-only target motion analysis with the possibility particle filter."""

__version__ = "0.1.0"

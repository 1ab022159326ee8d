"""The package version, in a module of its own: the modules that record it
(render metadata, batch manifests, ``lentis --version``) import it from here,
not from ``lentis`` itself, which imports them."""

__version__ = "0.1.0"

"""Looking at results: ``singval view`` (a local web page of a run folder or a results database, trame +
pyvista), ``singval view PATH --export scene.html`` (an offline HTML file) and :func:`show` in Jupyter.

Reads run folders and databases only (no maths); needs the ``view`` extra (``pip install 'singval[view]'``).
"""

from singval.view.errors import ViewError
from singval.view.notebook import show

__all__ = ["ViewError", "export_html", "serve", "show"]


def export_html(path, out, **kwargs):
    """See :func:`singval.view.export.export_html`."""
    from singval.view.export import export_html as _export

    return _export(path, out, **kwargs)


def serve(path, **kwargs):
    """See :func:`singval.view.server.serve`."""
    from singval.view.server import serve as _serve

    return _serve(path, **kwargs)

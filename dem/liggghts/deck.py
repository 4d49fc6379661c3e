"""Rendering LIGGGHTS decks from Jinja2 templates (StrictUndefined).

Templates ship inside the package (``dem.templates``, the project's
``templates/`` folder); a user's own folder, given as ``template_dir`` or in
``$DEM_TEMPLATES``, is searched first, so a file of the same name overrides
the shipped one.
"""
from __future__ import annotations

import os
from importlib import resources

import jinja2

from ..errors import DemError


class DeckError(DemError):
    """A deck could not be rendered (for example a missing template variable)."""


def environment(template_dir: str | None = None) -> jinja2.Environment:
    dirs = []
    user = template_dir or os.environ.get("DEM_TEMPLATES")
    if user:
        dirs.append(str(user))
    dirs.append(str(resources.files("dem.templates")))
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(dirs),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def render(name: str, context: dict, template_dir: str | None = None, run: str = "") -> str:
    """Render template ``name``; a missing variable raises :class:`DeckError`."""
    try:
        return environment(template_dir).get_template(name).render(**context)
    except jinja2.UndefinedError as exc:
        raise DeckError(f"{run or name}: template {name}: {exc.message}") from None
    except jinja2.TemplateNotFound as exc:
        raise DeckError(f"{run or name}: template not found: {exc.name}") from None

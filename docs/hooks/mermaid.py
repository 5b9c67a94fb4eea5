"""mkdocs hook: the site serves its own copy of mermaid, so diagrams render offline.

Material draws ``mermaid`` code blocks with the global ``mermaid`` object and loads it
from a CDN only when none is on the page. This hook adds the copy that ``npm ci`` put in
``node_modules/`` (pinned in ``package.json``) to the site as
``assets/javascripts/mermaid.min.js`` and loads it on every page.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

_SOURCE = Path("node_modules/mermaid/dist/mermaid.min.js")
_SITE_PATH = "assets/javascripts/mermaid.min.js"


def _source(config: MkDocsConfig) -> Path:
    source = Path(config.config_file_path).parent / _SOURCE
    if not source.is_file():
        raise PluginError(
            f"The docs site serves its own mermaid, and {source} does not exist: run "
            "`npm ci` in the repository root (package.json pins the version)."
        )
    return source


def on_config(config: MkDocsConfig) -> MkDocsConfig:
    _source(config)
    config.extra_javascript.append(_SITE_PATH)
    return config


def on_files(files: Files, config: MkDocsConfig) -> Files:
    files.append(File.generated(config, _SITE_PATH, abs_src_path=str(_source(config))))
    return files

"""MkDocs hooks of the documentation site: the toolkit's version in the site's name (the one version
source, cdem_post/shared/version.py), and the engine's runtime keys as a table generated from the
engine's own schema (``<!-- runtime-keys -->`` in a page)."""

from __future__ import annotations


def on_config(config):
    from cdem_post.shared.version import __version__

    config["site_name"] = f"cdem toolkit {__version__}"
    return config


def runtime_keys_table() -> str:
    from cdem_engine.runtime import KEYS

    rows = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for name, key in KEYS.items():
        default = "" if key.default is None else f"`{key.default}`"
        doc = (key.doc or "").replace("|", "\\|").replace("\n", " ")
        rows.append(f"| `{name}` | {default} | {key.unit or ''} | {doc} |")
    return "\n".join(rows)


def on_page_markdown(markdown, page, config, files):
    if "<!-- runtime-keys -->" in markdown:
        markdown = markdown.replace("<!-- runtime-keys -->", runtime_keys_table())
    return markdown

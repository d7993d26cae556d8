"""Point the lessons at a fork: ``python scripts/set_repo.py OWNER/NAME``.

The repository's GitHub ``owner/name`` appears in every lesson's setup cell (the clone) and "Open in
Colab" badge, in the README's badges, and in ``REPO_SLUG`` of ``ddpg_lib/lessons/notebook_setup.py``.
This replaces it everywhere, checking the slug against GitHub's rules first and each new text before
anything is written; the files are written atomically, ``notebook_setup.py`` last, so an interrupted run
leaves every file whole, and running the command again (it reads the current slug from there) finishes
the job or undoes it. One line per file changed; one line on stderr and exit code 2 on an error.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from ddpg_lib.run.files import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
SLUG_SOURCE = Path("ddpg_lib", "lessons", "notebook_setup.py")  # holds REPO_SLUG; written last

# GitHub's rules: an owner (user or organisation) has 1-39 letters, digits or single hyphens, neither
# first nor last; a repository name 1-100 letters, digits, ".", "-" or "_", other than "." and "..".
OWNER_PATTERN = re.compile(r"[A-Za-z0-9](?:-?[A-Za-z0-9]){0,38}")
NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]{1,100}")
_SLUG_LINE = re.compile(r'^REPO_SLUG = "([^"\n]*)"$', re.MULTILINE)


def check_slug(slug: str) -> str:
    """``slug`` if it is a GitHub ``owner/name``, else ``ValueError`` saying which rule it breaks."""
    if not isinstance(slug, str) or slug.count("/") != 1:
        raise ValueError(f"slug must look like owner/name, got {slug!r}")
    owner, name = slug.split("/")
    if len(owner) > 39 or not OWNER_PATTERN.fullmatch(owner):
        raise ValueError(f"slug: the owner {owner!r} must be 1-39 letters, digits or single hyphens, "
                         "not starting or ending with a hyphen (GitHub's rule)")
    if not NAME_PATTERN.fullmatch(name) or name in (".", "..") or name.lower().endswith(".git"):
        raise ValueError(f"slug: the repository name {name!r} must be 1-100 letters, digits, '.', '-' or '_', "
                         "not '.', '..' or ending in .git (GitHub's rule)")
    return slug


def set_repo(slug: str, root: Path = ROOT) -> list[Path]:
    """Replace the repository slug in the README, every lesson and ``SLUG_SOURCE`` under ``root``
    (see the module docstring); returns the files changed."""
    check_slug(slug)
    root = Path(root)
    source = root / SLUG_SOURCE
    current = _current_slug(source)
    files = [root / "README.md", *sorted((root / "notebooks").glob("[0-9]*.*")), source]
    new_texts = {}
    for path in files:
        text = path.read_text(encoding="utf-8") if path.is_file() else ""
        if current != slug and current in text:
            new_texts[path] = _still_valid(path, text.replace(current, slug))
    for path, text in new_texts.items():
        atomic_write_text(path, text)
    return list(new_texts)


def _current_slug(source: Path) -> str:
    """The slug that ``REPO_SLUG = "..."`` in ``source`` holds (what an earlier run wrote)."""
    found = _SLUG_LINE.search(source.read_text(encoding="utf-8"))
    if found is None:
        raise ValueError(f"{source}: no REPO_SLUG line to read the current slug from")
    return found.group(1)


def _still_valid(path: Path, text: str) -> str:
    """``text`` if it still parses as what ``path`` is (JSON for ``.ipynb``, Python for ``.py``)."""
    try:
        if path.suffix == ".ipynb":
            json.loads(text)
        elif path.suffix == ".py":
            compile(text, str(path), "exec")
    except (ValueError, SyntaxError) as err:
        raise ValueError(f"{path}: the new slug would break the file ({type(err).__name__}: {err}); "
                         "nothing was written") from None
    return text


def main(argv: list[str]) -> int:
    """``OWNER/NAME``: one line per file changed; one line on stderr and exit code 2 on an error."""
    if len(argv) != 1:
        print("usage: python scripts/set_repo.py OWNER/NAME", file=sys.stderr)
        return 2
    try:
        changed = set_repo(argv[0])
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for path in changed:
        print(f"updated {path}")
    if not changed:
        print(f"the repository is {argv[0]} already: nothing to change")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

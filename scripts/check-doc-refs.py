#!/usr/bin/env python3
"""Fail when a file of the repository refers to a document or file the repository lacks.

Checked in every tracked text file: markdown links to local files, every mention of a `*.md`
document, and every path under the repository's own folders (docs/, scripts/, api/, docker/,
policies/, scenarios/, web/, examples/, benches/, tests/, python/) that names a file by its
extension. Paths resolve against the repository root, then against the mentioning file's folder.
Files a command writes (a batch run's `summary.md`, ...) are not documents of the repository:
they are listed in WRITTEN below with where they come from.

Usage: scripts/check-doc-refs.py   (exit 1 and one line per dead reference when there are any)
"""
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Names of files that commands write into their output folders, mentioned by name in the docs.
WRITTEN = {
    "summary.md",  # skycover run / nav-eval / land-eval / the noise and paper reproductions
    "table.md",  # scripts/noise-robustness.sh, beside the noise summary
}

TEXT_SUFFIXES = {
    ".md", ".rs", ".yaml", ".yml", ".sh", ".py", ".toml", ".html", ".js", ".css", ".txt",
    ".sbatch", ".json",
}
FOLDERS = ("docs", "scripts", "api", "docker", "policies", "scenarios", "web", "examples",
           "benches", "tests", "python", "src")
EXTENSIONS = r"md|yaml|yml|json|sh|py|svg|png|csv|safetensors|rs|html|js|css|sbatch|toml"

MARKDOWN_LINK = re.compile(r"\]\(([^)\s]+)\)")
MD_MENTION = re.compile(r"(?<![\w/.$-])((?:[\w.-]+/)*\w[\w.-]*\.md)\b")
FOLDER_PATH = re.compile(
    r"(?<![\w/.$-])((?:%s)/(?:[\w.-]+/)*[\w.-]+\.(?:%s))\b" % ("|".join(FOLDERS), EXTENSIONS)
)


def tracked_text_files():
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True,
                            capture_output=True).stdout.decode().split("\0")
    for name in listed:
        path = ROOT / name
        if name and (path.suffix in TEXT_SUFFIXES or path.name == "Dockerfile") and path.is_file():
            # Vendored bundles and lock files hold no references of the project.
            if "/vendor/" in name or path.stat().st_size > 2_000_000:
                continue
            yield name, path


def exists(ref, mentioned_in):
    ref = ref.split("#", 1)[0]
    if not ref:
        return True
    return (ROOT / ref).exists() or (mentioned_in.parent / ref).exists()


def main():
    dead = []
    for name, path in tracked_text_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            refs = set()
            for target in MARKDOWN_LINK.findall(line):
                if not re.match(r"^(https?:|mailto:|#|<)", target):
                    refs.add(target)
            for ref in MD_MENTION.findall(line):
                if ref.rsplit("/", 1)[-1] not in WRITTEN:
                    refs.add(ref)
            # Tests build their fixture trees (a policies folder, ...) in temporary folders.
            if not name.startswith("tests/"):
                refs.update(FOLDER_PATH.findall(line))
            for ref in sorted(refs):
                if "*" in ref or "<" in ref or "{" in ref:
                    continue
                if not exists(ref, path):
                    dead.append(f"{name}:{number}: `{ref}` is not in the repository")
    for line in dead:
        print(line)
    if dead:
        print(f"{len(dead)} dead reference(s)", file=sys.stderr)
        return 1
    print("every referenced document is in the repository")
    return 0


if __name__ == "__main__":
    sys.exit(main())

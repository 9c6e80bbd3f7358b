#!/usr/bin/env python3
"""Checks that every relative link and every file path cited in README.md, docs/*.md and
bench/README.md resolves in the source tree.

Links: [text](target) and <img src="target">; a target that is not a URL must name an existing
file or folder relative to the page, and an anchor (#section) in a link to a Markdown page
must be one of that page's headings. Paths: inline code spans that look like a path in the
tree (they start with one of the project's top-level folders, or are a top-level file name
of a source or script type) must exist: a path relative to the project root, a bare name
somewhere in the tree. Spans with placeholders
(<part>, NAME, *, $VAR, {a,b}) and build outputs (build/...) are not files and are skipped.

usage: check_links.py [ROOT]    exit status 0 when everything resolves, 1 otherwise
       check_links.py --self-test  checks the checker on a small tree with known faults
"""
import os
import re
import sys

TOP_DIRS = ("host/", "kernels/", "include/", "tests/", "bench/", "scripts/", "docs/", "cmake/",
            "web/", "python/", "examples/", ".ci/")
BARE_FILE = re.compile(r"^[A-Za-z0-9_.-]+\.(md|cff|sh|py|cpp|hpp|cl|h)$")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
IMG = re.compile(r"<img[^>]*\bsrc=\"([^\"]+)\"")
CODE = re.compile(r"`([^`\n]+)`")
PLACEHOLDER = re.compile(r"[<>*${}|\s]|\bNAME\b|\bN\b|\.\.\.|\bX\b")


def slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to '-'."""
    h = re.sub(r"`|\*\*|\*|_(?=\w)|(?<=\w)_", "", heading.strip().lower())
    h = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", h)
    h = re.sub(r"[^\w\- ]", "", h, flags=re.UNICODE)
    return h.replace(" ", "-")


def anchors(path, cache={}):
    if path not in cache:
        found, seen, fence = set(), {}, False
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.lstrip().startswith("```"):
                    fence = not fence
                m = None if fence else re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
                if m:
                    s = slug(m.group(1))
                    n = seen.get(s, 0)
                    seen[s] = n + 1
                    found.add(s if n == 0 else f"{s}-{n}")
        cache[path] = found
    return cache[path]


def tree_names(root, cache={}):
    """The file names of the source tree (build folders and .git left out)."""
    if root not in cache:
        names = set()
        for d, subdirs, files in os.walk(root):
            subdirs[:] = [s for s in subdirs if s != ".git" and not s.startswith("build")]
            names.update(files)
        cache[root] = names
    return cache[root]


def pages(root):
    out = [os.path.join(root, "README.md"), os.path.join(root, "bench", "README.md")]
    docs = os.path.join(root, "docs")
    out += sorted(os.path.join(docs, f) for f in os.listdir(docs) if f.endswith(".md"))
    return [p for p in out if os.path.exists(p)]


def check_page(root, page):
    problems = []
    rel = os.path.relpath(page, root)
    with open(page, encoding="utf-8") as f:
        text = f.read()
    # Fenced blocks hold commands and output, not links.
    prose = re.sub(r"^```.*?^```", lambda m: "\n" * m.group(0).count("\n"), text,
                   flags=re.S | re.M)
    for lineno, line in enumerate(prose.split("\n"), 1):
        targets = LINK.findall(line) + IMG.findall(line)
        for t in targets:
            if re.match(r"^[a-z][a-z0-9+.-]*:", t):  # http:, https:, mailto:
                continue
            path, _, anchor = t.partition("#")
            dest = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
            if not os.path.exists(dest):
                problems.append(f"{rel}:{lineno}: link '{t}': no such file {os.path.relpath(dest, root)}")
            elif anchor and dest.endswith(".md") and anchor not in anchors(dest):
                problems.append(f"{rel}:{lineno}: link '{t}': no heading '#{anchor}' in "
                                f"{os.path.relpath(dest, root)}")
        for span in CODE.findall(line):
            span = span.strip().rstrip(".,:;")
            if " " in span or PLACEHOLDER.search(span) or span.startswith(("build/", "../")):
                continue
            path = span.split(":")[0]  # file:line
            if span.startswith(TOP_DIRS):
                if not os.path.exists(os.path.join(root, path)):
                    problems.append(f"{rel}:{lineno}: path `{span}` does not exist")
            elif BARE_FILE.match(path) and path not in tree_names(root):
                problems.append(f"{rel}:{lineno}: file `{span}` is nowhere in the tree")
    return problems


def self_test():
    import tempfile
    with tempfile.TemporaryDirectory() as root:
        os.makedirs(os.path.join(root, "docs"))
        os.makedirs(os.path.join(root, "host"))
        open(os.path.join(root, "host", "there.cpp"), "w").close()
        with open(os.path.join(root, "docs", "page.md"), "w") as f:
            f.write("# Page\n\n## Some `code` part\n")
        with open(os.path.join(root, "README.md"), "w") as f:
            f.write("# T\n[ok](docs/page.md#some-code-part) [ok](#t) `host/there.cpp` `there.cpp`\n"
                    "`bench/<part>.json` `build/bin/x` [ok](https://example.org/x.md)\n"
                    "[bad](docs/missing.md) [bad](docs/page.md#nope) `host/gone.cpp` `gone.py`\n"
                    "```\n[fenced](not-a-link.md)\n```\n")
        found = []
        for page in pages(root):
            found += check_page(root, page)
        want = ["docs/missing.md", "#nope", "host/gone.cpp", "gone.py"]
        ok = len(found) == len(want) and all(any(w in p for p in found) for w in want)
        print("check_links self-test: " + ("ok" if ok else "FAILED:\n" + "\n".join(found)))
        return 0 if ok else 1


def main():
    if sys.argv[1:] == ["--self-test"]:
        return self_test()
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                           os.path.join(os.path.dirname(__file__), ".."))
    problems, n = [], 0
    for page in pages(root):
        n += 1
        problems += check_page(root, page)
    for p in problems:
        print(p, file=sys.stderr)
    print(f"check_links: {n} pages, {len(problems)} unresolved link(s) or path(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

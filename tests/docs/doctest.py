#!/usr/bin/python3
"""Runs the console and sh blocks of README.md and docs/*.md against this build.

An sh block is a list of commands whose output is not shown: each must exit 0.
A console block is a fenced block marked `console`. Its `$ ` lines are commands (a command
continues on the next lines while bash finds it incomplete); the lines up to the next
command are its output. Each block runs in a scratch directory where `build` is this
build and `build/bin` is on PATH, its commands one after another (files persist, and `$?`
is the previous command's status). A block that talks to 127.0.0.1 gets an otoc-server of
its own on a free port; a command that starts otoc-server itself or kills it stands for
that server. A block marked `file=NAME` (```json file=c2-theta.json) is written to NAME in the
scratch directory of every console block of its file. Output is compared by shape: line for line, a line `...` stands for any
lines, `{...}` or `...` inside a line for any text, a job or sweep id for any id (later
commands get the real one), and a number for any number unless it has 9 or more
significant digits: those (J, theta) must be printed exactly. Every relative link must
name a file that exists, and its #anchor a heading of that file, and every path of the
tree named in backquotes must exist; every flag of
`otoc-server --help` must be in docs/operations.md and every operation of the OpenAPI
document in docs/api.md.
"""
import argparse
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

# Commands left out, with why: they need a cluster scheduler, Docker, root and apt, or
# run for minutes. Matched against the command's first word (or the whole command).
EXCLUDED = {
    "sbatch": "needs Slurm",
    "srun": "needs Slurm",
    "kubectl": "needs Kubernetes",
    "docker": "needs a Docker daemon",
    "make": "builds and installs (minutes)",
    "./make.sh": "builds and installs (minutes)",
    "scripts/setup.sh": "installs Debian packages as root",
    "cmake": "builds the project (minutes)",
    "ctest": "runs the whole suite, this test among it (minutes)",
}
EXCLUDED_PATTERNS = [
    (re.compile(r"\bbench\b|_bench\.|hostile_load|load\.sh"), "a benchmark (minutes)"),
    (re.compile(r"pip install|-m build\b"), "builds the Python package (minutes)"),
]

ULID = r"[0-9A-HJKMNP-TV-Z]{26}"
NUMBER = r"-?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
TOKEN = re.compile(rf"({ULID})|(\{{\.\.\.\}}|\.\.\.)|({NUMBER})")


def given_files(path):
    """The blocks marked `file=NAME` (```json file=c2-theta.json): {NAME: text}."""
    out, name, body = {}, None, None
    for line in path.read_text().split("\n"):
        m = re.match(r"```\w*\s+file=(\S+)", line.strip())
        if body is None and m:
            name, body = m.group(1), []
        elif body is not None and line.strip() == "```":
            out[name] = "\n".join(body) + "\n"
            name, body = None, None
        elif body is not None:
            body.append(line)
    return out


def blocks(path):
    """Yields (line number, [lines]) for each console or sh block of a Markdown file; an
    sh block's lines become commands with no output shown."""
    lines = path.read_text().split("\n")
    i = 0
    while i < len(lines):
        kind = lines[i].strip()
        if kind in ("```console", "```sh"):
            start, body = i + 1, []
            i += 1
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            if kind == "```sh":
                body = [f"$ {line}" if line.strip() else line for line in body]
                body = [line for line in body if line.strip()]
            yield start + 1, body
        i += 1


def complete(command):
    if command.endswith("\\"):
        return False
    return subprocess.run(["bash", "-n", "-c", command], capture_output=True).returncode == 0


def commands(body):
    """Splits a block into [(command, [expected output lines])]."""
    out, i = [], 0
    while i < len(body):
        if not body[i].startswith("$ "):
            raise ValueError(f"output before the first command: {body[i]!r}")
        command = body[i][2:]
        i += 1
        while not complete(command) and i < len(body):
            command += "\n" + body[i]
            i += 1
        expected = []
        while i < len(body) and not body[i].startswith("$ "):
            expected.append(body[i])
            i += 1
        out.append((command, expected))
    return out


def excluded(command):
    words = command.split()
    while len(words) > 1 and re.match(r"[A-Za-z_][A-Za-z0-9_]*=", words[0]):
        words = words[1:]
    first = words[0]
    if first in EXCLUDED:
        return EXCLUDED[first]
    for pattern, why in EXCLUDED_PATTERNS:
        if pattern.search(command):
            return why
    return None


def significant_digits(number):
    mantissa = re.split(r"[eE]", number)[0].lstrip("-").replace(".", "").lstrip("0")
    return len(mantissa)


def line_regex(expected):
    """A regex for one expected line, and the ids it holds in order."""
    parts, ids, pos = [], [], 0
    for m in TOKEN.finditer(expected):
        parts.append(re.escape(expected[pos : m.start()]))
        if m.group(1):
            parts.append(f"({ULID})")
            ids.append(m.group(1))
        elif m.group(2):
            parts.append(".*")
        else:
            number = m.group(3)
            preceded = m.start() > 0 and (expected[m.start() - 1].isalnum() or expected[m.start() - 1] == "_")
            if preceded or significant_digits(number) >= 9:
                parts.append(re.escape(number))
            else:
                parts.append(NUMBER)
        pos = m.end()
    parts.append(re.escape(expected[pos:]))
    return re.compile("".join(parts) + r"\s*$"), ids


def match(expected, actual, ids):
    """Whether the actual lines have the expected shape; fills ids (printed -> real)."""
    if not expected:
        return not actual
    if expected[0].strip() == "...":
        return any(match(expected[1:], actual[k:], ids) for k in range(len(actual) + 1))
    if not actual:
        return False
    regex, printed = line_regex(expected[0])
    m = regex.match(actual[0].rstrip())
    if not m:
        return False
    found = dict(zip(printed, m.groups()))
    if not match(expected[1:], actual[1:], ids):
        return False
    ids.update(found)
    return True


class Server:
    def __init__(self, server, static, scratch):
        self.proc = subprocess.Popen(
            [server, "--port", "0", "--data-dir", str(scratch / "server-data"),
             "--static-dir", static, "--workers", "2", "--log-level", "warn"],
            stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)", line)
        if not m:
            self.stop()
            raise RuntimeError(f"otoc-server did not print its address: {line!r}")
        self.port = m.group(1)

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def run_block(where, body, build, source, given, results):
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="otoc-doctest-"))
    (scratch / "build").symlink_to(build)
    for name, text in given.items():
        (scratch / name).write_text(text)
    env = dict(os.environ, PATH=f"{build}/bin:{os.environ['PATH']}")
    server, ids, rc, ok = None, {}, 0, True
    steps = commands(body)
    whole = [why for why in map(excluded, (c for c, _ in steps)) if why]
    if whole:  # a block's later commands need its earlier ones: one left out leaves all out
        for command, _ in steps:
            results["excluded"].append(f"{where}: {command.splitlines()[0]}  ({excluded(command) or 'its block: ' + whole[0]})")
        steps = []
    try:
        for command, expected in steps:
            why = excluded(command)
            if why:
                results["excluded"].append(f"{where}: {command.splitlines()[0]}  ({why})")
                continue
            if re.match(r"(build/bin/)?otoc-server\b", command):
                server = server or Server(f"{build}/bin/otoc-server", f"{source}/static", scratch)
                results["run"] += 1
                continue
            if re.match(r"kill %1\b", command):
                results["run"] += 1
                continue
            if "127.0.0.1:" in command and server is None:
                server = Server(f"{build}/bin/otoc-server", f"{source}/static", scratch)
            real = re.sub(r"127\.0\.0\.1:\d+", f"127.0.0.1:{server.port}", command) if server else command
            for printed, actual_id in ids.items():
                real = real.replace(printed, actual_id)
            try:
                done = subprocess.run(["bash", "-c", f"(exit {rc}); {real}"], cwd=scratch, env=env,
                                      stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, timeout=120)
                rc, text = done.returncode, done.stdout
            except subprocess.TimeoutExpired as e:
                rc, text = 124, f"(no end after 120 s) {e.output or ''}"
            actual = text.rstrip("\n").split("\n") if text.strip() else []
            results["run"] += 1
            if not match(expected, actual, ids):
                ok = False
                results["failed"].append(
                    f"{where}: $ {command}\n--- expected\n" + "\n".join(expected)
                    + "\n--- got\n" + "\n".join(actual))
                break
    finally:
        if server:
            server.stop()
        shutil.rmtree(scratch, ignore_errors=True)
    return ok


def slug(heading):
    """GitHub's anchor for a heading."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def broken_links(path):
    """Relative links of a Markdown file whose file or heading does not exist."""
    out, text = [], path.read_text()
    text_no_code = re.sub(r"```.*?```", "", text, flags=re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text_no_code):
        if re.match(r"[a-z]+:", target):
            continue
        file, _, anchor = target.partition("#")
        where = (path.parent / file).resolve() if file else path
        if not where.exists():
            out.append(f"{path.name}: {target}: no such file")
        elif anchor and where.suffix == ".md":
            headings = re.findall(r"^#+ (.*)$", re.sub(r"```.*?```", "", where.read_text(), flags=re.S), re.M)
            if anchor not in {slug(h) for h in headings}:
                out.append(f"{path.name}: {target}: no such heading")
    root = path.parent if path.parent.name != "docs" else path.parent.parent
    for named in sorted(set(re.findall(r"`((?:core|codec|cli|server|static|tests|scripts|docker|python|docs)/[\w./-]+)`", text))):
        if not (root / named).exists():
            out.append(f"{path.name}: `{named}`: no such file in the tree")
    return out


def undocumented(build, source, scratch_parent=None):
    """Flags of `otoc-server --help` missing from docs/operations.md, and operations of the
    OpenAPI document missing from docs/api.md."""
    out = []
    ops = (source / "docs" / "operations.md").read_text()
    helptext = subprocess.run([f"{build}/bin/otoc-server", "--help"], capture_output=True, text=True).stdout
    for flag in sorted(set(re.findall(r"^\s*(--[a-z][a-z-]*)", helptext, re.M))):
        if flag != "--help" and f"`{flag}" not in ops:
            out.append(f"docs/operations.md: no {flag} (otoc-server --help has it)")
    api = (source / "docs" / "api.md").read_text()
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="otoc-doctest-"))
    server = Server(f"{build}/bin/otoc-server", f"{source}/static", scratch)
    try:
        import json
        import urllib.request

        with urllib.request.urlopen(f"http://127.0.0.1:{server.port}/api/v1/openapi.json") as r:
            spec = json.load(r)
        for path, item in spec["paths"].items():
            for method in item:
                if method in ("get", "post", "put", "patch", "delete") and f"{method.upper()} {path}`" not in api:
                    out.append(f"docs/api.md: no {method.upper()} {path} (the OpenAPI document has it)")
    finally:
        server.stop()
        shutil.rmtree(scratch, ignore_errors=True)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--source", required=True, help="the repository's root")
    parser.add_argument("--build", required=True, help="the build directory (with bin/)")
    parser.add_argument("files", nargs="*", help="Markdown files (default README.md, docs/*.md)")
    args = parser.parse_args()
    source = pathlib.Path(args.source).resolve()
    build = pathlib.Path(args.build).resolve()
    files = [pathlib.Path(f) for f in args.files] or [source / "README.md", *sorted((source / "docs").glob("*.md"))]
    results = {"run": 0, "excluded": [], "failed": []}
    count = 0
    for path in files:
        given = given_files(path)
        for line, body in blocks(path):
            count += 1
            run_block(f"{path.relative_to(source) if path.is_relative_to(source) else path}:{line}",
                      body, build, source, given, results)
    links = [b for path in files for b in broken_links(path)]
    if not args.files:
        links += undocumented(build, source)
    for b in links:
        print(f"MISSING: {b}")
    for e in results["excluded"]:
        print(f"excluded: {e}")
    for f in results["failed"]:
        print(f"FAILED: {f}\n")
    print(f"{count} blocks, {results['run']} commands run, "
          f"{len(results['excluded'])} excluded, {len(results['failed'])} failed")
    if count == 0:
        print("no block found")
        return 1
    return 1 if results["failed"] or links else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/python3
"""Every response the server tests received, held to the served OpenAPI document.

Usage: validate_responses.py OTOC_SERVER RESPONSES_DIR

The API, sweep and cluster tests record each response their clients get
(tests/server/support.cpp, one JSON line each in RESPONSES_DIR). This starts the
server binary once to read its /api/v1/openapi.json, then, for each response to
a path of the document: the status must be one the operation documents, the
media type one that status documents, and the body must validate (JSON Schema
2020-12, Debian's python3-jsonschema) against the schema the document gives for
it; each event of an event stream against the schema its x-events names. A
member the code writes and the document does not describe fails here, as every
schema of the service is closed (additionalProperties: false).
"""

import collections
import json
import re
import subprocess
import sys
import tempfile
import urllib.request
from pathlib import Path

from jsonschema import Draft202012Validator

server, responses_dir = sys.argv[1], Path(sys.argv[2])


def served_document():
    with tempfile.TemporaryDirectory() as root:
        (Path(root) / "static").mkdir()
        proc = subprocess.Popen([server, "--port", "0", "--data-dir", root, "--static-dir",
                                 str(Path(root) / "static"), "--log-level", "off"],
                                stdout=subprocess.PIPE, text=True)
        try:
            line = proc.stdout.readline()
            url = re.search(r"http://\S+", line)
            if not url:
                sys.exit(f"otoc-server did not say where it listens: {line!r}")
            with urllib.request.urlopen(url.group(0) + "/api/v1/openapi.json", timeout=20) as r:
                return json.loads(r.read())
        finally:
            proc.terminate()
            proc.wait(timeout=30)


doc = served_document()
prefix = doc["servers"][0]["url"]


def resolve(node):
    while isinstance(node, dict) and "$ref" in node and node["$ref"].startswith("#/components/"):
        _, _, kind, name = node["$ref"].split("/")
        if kind == "schemas":
            return node
        node = doc["components"][kind][name]
    return node


# Path templates as patterns, most literal first so that /jobs/{id} does not
# take what another template names exactly.
routes = []
for template, item in doc["paths"].items():
    pattern = "^" + re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(template)) + "$"
    routes.append((template.count("{"), re.compile(pattern), template, item))
routes.sort(key=lambda r: r[0])

validators = {}


def validator(schema):
    key = json.dumps(schema, sort_keys=True)
    if key not in validators:
        root = dict(schema)
        root["components"] = doc["components"]
        validators[key] = Draft202012Validator(root)
    return validators[key]


def errors_of(schema, value):
    return [f"{'/'.join(map(str, e.absolute_path)) or '(body)'}: {e.message[:240]}"
            for e in validator(schema).iter_errors(value)]


def sse_events(text):
    """(event name, id or None, data text) of each event of a stream."""
    for block in text.replace("\r\n", "\n").split("\n\n"):
        name, ident, data = "message", None, []
        lines = [line for line in block.split("\n") if line and not line.startswith(":")]
        if not lines or all(line.startswith("retry:") for line in lines):
            continue
        for line in lines:
            field, _, value = line.partition(":")
            value = value[1:] if value.startswith(" ") else value
            if field == "event":
                name = value
            elif field == "id":
                ident = value
            elif field == "data":
                data.append(value)
        yield name, ident, "\n".join(data)


records = []
for f in sorted(responses_dir.glob("responses-*.jsonl")):
    for line in f.read_text().split("\n"):
        if not line:
            continue
        records.append(json.loads(line))
if not records:
    sys.exit(f"no responses recorded under {responses_dir}: did the server tests run?")

failures = collections.Counter()
examples = {}
checked = collections.Counter()
outside = unsized = events = encoded = preflights = 0


def fail(what, record, why):
    key = (what, record["method"], record["path_template"], record["status"])
    failures[key] += 1
    examples.setdefault(key, f"{record['test']}: {record['method']} {record['path']}"
                             f"{'?' + record['query'] if record['query'] else ''} -> "
                             f"{record['status']}: {why}")


for r in records:
    path = r["path"]
    match = None
    if path.startswith(prefix + "/"):
        rest = path[len(prefix):]
        match = next((t for _, p, t, _ in routes if p.match(rest)), None)
    if match is None:
        outside += 1  # the dashboard's files, or a path the API does not have (404s)
        continue
    r["path_template"] = match
    if r["method"] == "OPTIONS":
        preflights += 1  # CORS preflight: the protocol's, on every path (--cors-origin)
        continue
    item = doc["paths"][match]
    method = "get" if r["method"] == "HEAD" else r["method"].lower()
    op = item.get(method)
    if op is None:
        if r["status"] != 405:
            fail("method not in the document", r, "")
        continue
    responses = op["responses"]
    response = responses.get(str(r["status"])) or responses.get("default")
    if response is None:
        fail("status not documented", r, f"documented: {sorted(responses)}")
        continue
    response = resolve(response)
    checked[(r["method"], match, r["status"])] += 1
    content = response.get("content")
    body = r.get("body")
    if body is None:
        unsized += 1
        continue
    if not content:
        if body and r["method"] != "HEAD":
            fail("a body where the document has none", r, body[:200])
        continue
    if r["method"] == "HEAD" or (r["status"] == 200 and not body and
                                 "text/event-stream" in content):
        continue  # no body to check (a HEAD, or a stream read by a receiver)
    media = r["content_type"].split(";")[0].strip()
    if media not in content:
        fail("media type not documented", r, f"{media} (documented: {sorted(content)})")
        continue
    spec = content[media]
    if media == "text/event-stream":
        kinds = spec.get("x-events", {})
        for name, ident, data in sse_events(body):
            events += 1
            if name not in kinds:
                fail("event not documented", r, name)
                continue
            errs = errors_of(kinds[name], json.loads(data))
            if errs:
                fail(f"event {name} does not validate", r, errs[:3])
        continue
    value = body
    if media.endswith("json"):
        try:
            value = json.loads(body)
        except json.JSONDecodeError as e:
            if r.get("content_encoding"):  # compressed, as the test asked, and left so
                encoded += 1
            else:
                fail("not JSON", r, str(e))
            continue
    errs = errors_of(spec.get("schema", {}), value)
    if errs:
        fail("does not validate", r, errs[:3])

total = sum(checked.values())
print(f"{len(records)} responses recorded; {total} to {len({(m, t) for m, t, _ in checked})} "
      f"documented operations held to the document ({events} events), {outside} outside it, "
      f"{unsized} recorded by size only, {encoded} compressed, {preflights} CORS preflights")
for (method, template, status), n in sorted(checked.items()):
    print(f"  {n:6d}  {method} {template} {status}")
for key, n in sorted(failures.items(), key=lambda kv: -kv[1]):
    print(f"FAIL ({n}x) {key[0]}: {examples[key]}")
operations = {(m.upper(), t) for t, item in doc["paths"].items() for m in item if m != "parameters"}
missed = sorted(operations - {(m, t) for m, t, _ in checked})
if missed:  # a subset of the tests ran (the api test calls every operation)
    print(f"operations no recorded response came from: {missed}")
sys.exit(1 if failures else 0)

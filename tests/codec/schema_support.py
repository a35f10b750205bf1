"""Shared by the schema tests (tests/codec/test_schemas.py, tests/cli/test_cli_schemas.py):
the codec's schema bundle and a JSON Schema 2020-12 validator for each schema in it
(Debian's python3-jsonschema)."""

import copy
import json
import shutil
import subprocess
import sys

from jsonschema import Draft202012Validator


def run_tool(tool, mode, stdin=None):
    out = subprocess.run([tool, mode], input=None if stdin is None else json.dumps(stdin),
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        sys.exit(f"{tool} {mode} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


class Schemas:
    """The bundle, and a validator of each of its $defs by name."""

    def __init__(self, bundle, checked=True):
        if checked:
            Draft202012Validator.check_schema(bundle)  # a schema, by the 2020-12 meta-schema
        self.bundle = bundle
        self._validators = {}

    def names(self):
        return sorted(self.bundle["$defs"])

    def validator(self, name):
        if name not in self._validators:
            if name not in self.bundle["$defs"]:
                raise KeyError(f"no schema named {name}")
            schema = dict(self.bundle, **{"$ref": f"#/$defs/{name}"})
            self._validators[name] = Draft202012Validator(schema)
        return self._validators[name]

    def errors(self, name, doc):
        """Every way `doc` fails the schema `name`, as short lines."""
        return [f"{'/'.join(map(str, e.absolute_path)) or '(document)'}: {e.message[:300]}"
                for e in self.validator(name).iter_errors(doc)]

    def without(self, path, key):
        """A copy with the member `key` removed from the object schema at `path`
        (a list of keys into the bundle)."""
        bundle = copy.deepcopy(self.bundle)
        node = bundle
        for p in path:
            node = node[p]
        del node["properties"][key]
        if key in node.get("required", []):
            node["required"].remove(key)
        return Schemas(bundle, checked=False)


def object_schemas(node, path=()):
    """(path, node) of every object schema with members in a bundle, and its members."""
    if isinstance(node, dict):
        if isinstance(node.get("properties"), dict) and node["properties"]:
            yield list(path), node
        for key, value in node.items():
            if key == "properties":
                for name, sub in value.items():
                    yield from object_schemas(sub, path + ("properties", name))
            elif isinstance(value, (dict, list)):
                yield from object_schemas(value, path + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from object_schemas(value, path + (i,))


def shrink(doc, keep=3):
    """The document with every long array of numbers cut to its first few: the same
    members, for tests that validate it many times over."""
    if isinstance(doc, list):
        if len(doc) > keep and all(isinstance(v, (int, float)) for v in doc):
            return doc[:keep]
        return [shrink(v, keep) for v in doc]
    if isinstance(doc, dict):
        return {k: shrink(v, keep) for k, v in doc.items()}
    return doc


class Check:
    """Counts checks and failures; a failure is printed and the script exits 1 at the end."""

    def __init__(self):
        self.passed = 0
        self.failed = 0

    def __call__(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failed += 1
            print(f"FAIL: {what}")
        return ok

    def finish(self):
        print(f"{self.passed} passed, {self.failed} failed")
        sys.exit(1 if self.failed else 0)


# RFC 8785 by another hand: ECMAScript's JSON.stringify (its numbers and strings are
# JCS's) over keys sorted by UTF-16 code units, as Array.prototype.sort does.
SORTED_STRINGIFY = r"""
const sort = v => Array.isArray(v) ? v.map(sort)
  : v !== null && typeof v === 'object'
    ? Object.fromEntries(Object.keys(v).sort().map(k => [k, sort(v[k])])) : v;
let text = ''; process.stdin.on('data', d => text += d);
process.stdin.on('end', () => console.log(JSON.stringify(JSON.parse(text).map(
  v => JSON.stringify(sort(v))))));
"""


def node_jcs(values):
    """Each value's RFC 8785 text, by Node.js."""
    node = shutil.which("node")
    if not node:
        sys.exit("node is needed for the independent RFC 8785 check (scripts/setup.sh --test)")
    out = subprocess.run([node, "-e", SORTED_STRINGIFY], input=json.dumps(values),
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)

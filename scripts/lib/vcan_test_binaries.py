#!/usr/bin/env python3
"""List the vcan test binaries that `cargo test --no-run --message-format=json` built.

Usage: vcan_test_binaries.py METADATA_JSON BUILD_JSON

METADATA_JSON is `cargo metadata --format-version 1 --no-deps`, BUILD_JSON the JSON
message stream of the build. Declared vcan tests are the workspace members' test targets
named vcan_* (which includes every <member>/tests/vcan_*.rs). The vcan tests are never
skipped: if none is declared, or a declared one has no built executable, this fails.

Prints one line per test: NAME<TAB>EXECUTABLE<TAB>PACKAGE_DIR<TAB>PACKAGE_NAME.
"""

import glob
import json
import os
import sys


def declared_vcan_tests(metadata):
    """(manifest_path, target name) -> package name, for every vcan_* test target."""
    members = set(metadata["workspace_members"])
    declared = {}
    for package in metadata["packages"]:
        if package["id"] not in members:
            continue
        names = {
            target["name"]
            for target in package["targets"]
            if "test" in target["kind"] and target["name"].startswith("vcan_")
        }
        # A tests/vcan_*.rs that is not a target (autotests = false, ...) still counts:
        # it must not be silently left out.
        package_dir = os.path.dirname(package["manifest_path"])
        for path in glob.glob(os.path.join(package_dir, "tests", "vcan_*.rs")):
            names.add(os.path.basename(path)[: -len(".rs")])
        for name in names:
            declared[(package["manifest_path"], name)] = package["name"]
    return declared


def built_test_executables(build_json_path):
    """(manifest_path, target name) -> executable, for every vcan_* test binary built."""
    built = {}
    with open(build_json_path, encoding="utf-8") as stream:
        for line in stream:
            try:
                message = json.loads(line)
            except ValueError:
                continue
            if message.get("reason") != "compiler-artifact" or not message.get("executable"):
                continue
            target = message["target"]
            if "test" in target["kind"] and target["name"].startswith("vcan_"):
                built[(message["manifest_path"], target["name"])] = message["executable"]
    return built


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1], encoding="utf-8") as stream:
        declared = declared_vcan_tests(json.load(stream))
    built = built_test_executables(sys.argv[2])

    if not declared:
        sys.exit("error: the workspace has no vcan_* test; the vcan tests must not be skipped")
    missing = sorted(name for (manifest, name) in declared if (manifest, name) not in built)
    if missing:
        sys.exit("error: no test binary was built for " + ", ".join(missing))
    for (manifest, name), package_name in sorted(declared.items()):
        print("\t".join([name, built[(manifest, name)], os.path.dirname(manifest), package_name]))


if __name__ == "__main__":
    main()

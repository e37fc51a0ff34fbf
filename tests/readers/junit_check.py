#!/usr/bin/env python3
"""junit.xml validated by a reader no one here wrote (issue 17): `xmlschema` against the
Jenkins xunit plugin's `junit-10.xsd` (shipped beside this file, see README.md here), on a
campaign with a passing and a failing gate. Each test case must carry its measured value
(in `<system-out>`) and a time, the counts must match thresholds.json, and, as a control,
the schema must refuse the defect reported in the issue (a `skipped` attribute on
`<testsuites>`).

    python3 tests/readers/junit_check.py PROX_MC_BINARY

`.ci/run` installs xmlschema when it is missing and runs this after `cargo test`.
"""
import json
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

import xmlschema

binary = sys.argv[1]
here = os.path.dirname(os.path.abspath(__file__))
repo = os.path.dirname(os.path.dirname(here))
schema = xmlschema.XMLSchema(os.path.join(here, "junit-10.xsd"))
work = tempfile.mkdtemp()

text = open(os.path.join(repo, "campaigns/ci_smoke.yaml")).read()
impossible = "  - {controller: aft, metric: q_e_settle_s, stat: p50, max: 0.001}   # cannot pass\n"
marker = "thresholds:"
at = text.index("\n", text.index(marker)) + 1
text = text[:at] + impossible + text[at:]
campaign = os.path.join(work, "gates.yaml")
open(campaign, "w").write(text)
out = os.path.join(work, "out")
r = subprocess.run([binary, "run", campaign, "--runs", "2", "--out", out, "--quiet", "--no-plots"],
                   capture_output=True, text=True)
assert r.returncode == 1, f"a failing gate exits 1, got {r.returncode}\n{r.stderr}"

path = os.path.join(out, "junit.xml")
schema.validate(path)  # raises with the reason on any violation
gates = json.load(open(os.path.join(out, "thresholds.json")))["gates"]
root = ET.parse(path).getroot()
cases = root.findall("./testsuite/testcase")
assert len(cases) == len(gates) == 3, (len(cases), len(gates))
assert sum(1 for c in cases if c.find("failure") is not None) == sum(1 for g in gates if not g["passed"]) == 1
for case, gate in zip(cases, gates):
    assert case.get("time") is not None, case.attrib
    out_text = case.find("system-out").text
    assert gate["metric"] in out_text and gate["stat"] in out_text, out_text
    value = gate["value"]
    assert out_text.startswith("value = "), out_text
    shown = out_text[len("value = "):].split(" (")[0]
    if isinstance(value, (int, float)):
        assert float(shown) == float(value), (shown, value)
    verdict = "passed" if gate["passed"] else "FAILED"
    assert f": {verdict}" in out_text, out_text
suite = root.find("testsuite")
assert float(suite.get("time")) > 0 and root.get("failures") == "1", (suite.attrib, root.attrib)

# the control: the defect of the issue is refused by the same schema
bad = open(path).read().replace("<testsuites ", '<testsuites skipped="0" ', 1)
assert not schema.is_valid(bad), "the schema accepts a skipped attribute on testsuites: the check cannot fail"

print(f"xmlschema {xmlschema.__version__}: junit.xml is valid junit-10.xsd, values and times in every test case")

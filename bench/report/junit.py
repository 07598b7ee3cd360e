"""A run as JUnit XML for CI: one test case per acceptance check and one for the run itself
(failed when the run did not succeed: aborted, interrupted, the safe sequence not confirmed)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from bench.report.source import ReportSource


def junit_xml(source: ReportSource) -> str:
    """The JUnit XML text of the run."""
    summary = source.summary or {}
    checks = summary.get("acceptance", [])
    suite = ET.Element("testsuite", name=f"bench.{source.protocol}", tests=str(len(checks) + 1))
    failures = 0
    run_case = ET.SubElement(suite, "testcase", classname=f"bench.{source.protocol}", name="run",
                             time=_seconds(summary.get("wall_s")))
    if source.status != "success":
        failures += 1
        reason = summary.get("reason") or source.recording.reason or "the run did not finish"
        ET.SubElement(run_case, "failure", message=f"{source.status}: {reason}",
                      type=source.status).text = f"status {source.status}: {reason}"
    for check in checks:
        case = ET.SubElement(suite, "testcase", classname=f"bench.{source.protocol}",
                             name=str(check["name"]))
        if not check.get("passed"):
            failures += 1
            text = (f"{check['name']} = {check.get('value')} {check.get('unit', '')}, expected "
                    f"in [{check.get('low')}, {check.get('high')}]")
            ET.SubElement(case, "failure", message=text, type="acceptance").text = text
    suite.set("failures", str(failures))
    suite.set("errors", "0")
    trace = summary.get("traceability") or {}
    properties = ET.Element("properties")
    for key in ("run_id", "dut_serial", "dut_model", "operator", "bench_id",
                "software_version", "config_sha256", "config_git_commit"):
        if trace.get(key) is not None:
            ET.SubElement(properties, "property", name=key, value=str(trace[key]))
    suite.insert(0, properties)
    suites = ET.Element("testsuites", tests=suite.get("tests", "0"), failures=str(failures))
    suites.append(suite)
    ET.indent(suites)
    return ET.tostring(suites, encoding="unicode", xml_declaration=True) + "\n"


def write_junit(source: ReportSource, path: Path) -> None:
    path.write_text(junit_xml(source))


def _seconds(value: object) -> str:
    return f"{value:.3f}" if isinstance(value, float) and math.isfinite(value) else "0"

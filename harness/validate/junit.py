"""JUnit XML of a validation: a ``testcase`` per scene and shading mode, a ``failure`` with its diagnosis."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from harness.validate.runner import Case


def write_junit(path: str | Path, cases: Sequence[Case], command: str) -> None:
    """JUnit XML: a ``testcase`` per scene and shading mode, with a ``failure`` (the diagnosis) if failed."""
    from harness.atomic import atomic_path
    from harness.jsonio import dumps

    failures = sum(not c.passed for c in cases)
    suite = ET.Element("testsuite", name="harness validate", tests=str(len(cases)), failures=str(failures),
                       errors="0", time=f"{sum(c.seconds for c in cases):.3f}")
    ET.SubElement(ET.SubElement(suite, "properties"), "property", name="command", value=command)
    for case in cases:
        element = ET.SubElement(suite, "testcase", classname=f"validate.{case.scene}", name=case.shading,
                                time=f"{case.seconds:.3f}")
        if case.verdict is not None and case.verdict.method is not None:
            properties = ET.SubElement(element, "properties")
            ET.SubElement(properties, "property", name="identified_method", value=case.verdict.identified or "none")
            ET.SubElement(properties, "property", name="nearest_method", value=case.verdict.method.best)
            for factor, found in case.verdict.method.factors.items():  # each factor's fit, with its evidence
                runner = (f"; runner-up {found.runner_up} at {found.runner_up_distance:.3g}"
                          if found.runner_up is not None else "")
                fitted = f" ({found.fitted:.3g})" if found.fitted is not None else ""
                ET.SubElement(properties, "property", name=f"factor_{factor}",
                              value=f"{found.value}{fitted} at {found.distance:.3g}{runner}")
            for factor, value in case.verdict.method.conventions.items():
                ET.SubElement(properties, "property", name=f"convention_{factor}", value=value)
            if case.verdict.display:
                ET.SubElement(properties, "property", name="display", value=case.verdict.display)
        details = dumps(case.to_json(), indent=1)
        if not case.passed:
            failure = ET.SubElement(element, "failure", message=case.diagnosis, type="ValidationFailure")
            failure.text = "\n".join(filter(None, [*(case.verdict.failures if case.verdict else []),
                                                   case.stderr_tail, *case.files.values()]))
        ET.SubElement(element, "system-out").text = details
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        ET.ElementTree(suite).write(temporary, encoding="utf-8", xml_declaration=True)

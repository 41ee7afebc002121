"""scripts/test's closing report: how long each stage took, the 30 slowest tests of all stages, and the total.

Reads the stages' junit reports (``REPORTS/<stage>.xml``) and their times (``REPORTS/stages``: ``name seconds``
per line). The last line is the run's count, ``total: N passed, N failed, N skipped`` (errors count as failed).
"""

from __future__ import annotations

import pathlib
import sys
import xml.etree.ElementTree as ET


def main(reports: pathlib.Path, slowest: int = 30) -> None:
    cases: list[tuple[float, str]] = []
    passed = failed = skipped = 0
    for xml in sorted(reports.glob("*.xml")):
        for case in ET.parse(xml).getroot().iter("testcase"):
            name = f"{case.get('classname', '')}::{case.get('name', '')}"
            cases.append((float(case.get("time", 0.0)), name))
            if case.find("failure") is not None or case.find("error") is not None:
                failed += 1
            elif case.find("skipped") is not None:
                skipped += 1
            else:
                passed += 1
    print(f"\n[test] the {min(slowest, len(cases))} slowest tests:")
    for seconds, name in sorted(cases, reverse=True)[:slowest]:
        print(f"  {seconds:7.1f} s  {name}")
    stages = reports / "stages"
    if stages.exists():
        times = [line.split() for line in stages.read_text().splitlines()]
        print("[test] stages: " + ", ".join(f"{name} {int(sec) // 60} min {int(sec) % 60:02d} s"
                                            for name, sec in times))
    print(f"total: {passed} passed, {failed} failed, {skipped} skipped")


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]))

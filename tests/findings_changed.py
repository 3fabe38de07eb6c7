"""What a rerun changed in the findings: each statement of ``NN_findings.md`` before and after, side by side.

    git show <rev>:results/05_findings.md > /tmp/before/05_findings.md   # or copy results/ before a rerun
    .venv/bin/python tests/findings_changed.py /tmp/before results          # after the rerun

A statement is matched by its words up to its first "(" or ":" with every number masked (the same words
twice are matched in order); its verdict is what follows its last ": ".
Per notebook, a markdown table: the statement, its estimate and interval (or first numbers) before and after,
and its verdict when that changed. Statements found on one side only are listed too.
"""

import re
import sys
from pathlib import Path

NUMBER = re.compile(r"[-+±−]?\d+(?:,\d{3})*(?:\.\d+)?(?:e[-+]?\d+)?%?")
INTERVAL = re.compile(r"([-+−]?\d[\d,.]*%?) \[([^\]]+)\]")


def statements(path):
    """{masked key: (statement, verdict)} of a findings file's bullets."""
    out = {}
    for line in Path(path).read_text().splitlines():
        if not line.startswith("- "):
            continue
        text = line[2:].strip()
        head, _, verdict = text.rpartition(": ")
        key = NUMBER.sub("#", re.split(r" \(|: ", text, maxsplit=1)[0])
        while key in out:  # the same words twice: keep both, in order
            key += " (again)"
        out[key] = (text, verdict if head else "")
    return out


def numbers(text):
    """The statement's first "estimate [low, high]", else its first few numbers."""
    found = INTERVAL.search(text)
    return f"{found.group(1)} [{found.group(2)}]" if found else ", ".join(NUMBER.findall(text)[:4])


def table(before, after):
    rows, flips = [], 0
    for key in list(before) + [k for k in after if k not in before]:
        old, new = before.get(key), after.get(key)
        name = re.sub(r"\s+", " ", (old or new)[0].split(" (")[0])[:90].replace("|", "\\|")
        if old is None or new is None:
            rows.append(
                f"| {name} | {numbers(old[0]) if old else 'absent'} | {numbers(new[0]) if new else 'absent'} | |"
            )
            continue
        changed = NUMBER.sub("#", old[1]) != NUMBER.sub("#", new[1])
        flips += changed
        verdict = f"**{old[1][:60]} → {new[1][:60]}**" if changed else ""
        rows.append(f"| {name} | {numbers(old[0])} | {numbers(new[0])} | {verdict} |")
    head = "| statement | before | after | verdict changed |\n|---|---|---|---|\n"
    return head + "\n".join(rows), flips


if __name__ == "__main__":
    before_dir, after_dir = Path(sys.argv[1]), Path(sys.argv[2])
    total = 0
    for path in sorted(after_dir.glob("*_findings.md")):
        old = before_dir / path.name
        text, flips = table(statements(old) if old.exists() else {}, statements(path))
        total += flips
        print(f"### {path.name} ({flips} verdict{'s' * (flips != 1)} changed)\n\n{text}\n")
    print(f"{total} verdicts changed in all")

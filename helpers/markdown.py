"""Tables as GitHub markdown: a leaf that knows no experiment."""

COUNT_ROWS = ("count", "observations", "runs without a win")  # rows of counts, printed as integers


def frame_markdown(frame, floatfmt=".2f"):
    """A DataFrame as a GitHub markdown table (flattening two-level columns)."""
    frame = frame.copy()
    if frame.columns.nlevels > 1:
        frame.columns = [" / ".join(str(c) for c in col) for col in frame.columns]
    header = "| | " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|---" * (len(frame.columns) + 1) + "|"

    def cell(v, count):
        if isinstance(v, float) and count and v.is_integer():
            return str(int(v))
        return format(v, floatfmt) if isinstance(v, float) else str(v)

    rows = ["| " + str(idx) + " | " + " | ".join(cell(v, idx in COUNT_ROWS) for v in row) + " |"
            for idx, row in frame.iterrows()]
    return "\n".join([header, rule, *rows])

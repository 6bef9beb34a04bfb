# Shared by the calibration diagnosis scripts: one run's repetitions of the sequence, rebuilt from its
# attempts with the body model in order, as `experiment calibration` counts them.
def repetitions(attempts):
    """attempts: (from, to, success) in order, goals numbered from 1. A repetition starts at each
    attempt from goal 1 and succeeds when every pair in turn, back to goal 1, succeeds; one cut short
    (a failure, or an attempt from another goal than the one it must continue from) fails."""
    out, at = [], None  # at: the goal the repetition under way must continue from
    for a, b, ok in attempts:
        if a == 1:
            if at is not None:
                out.append(0)
            at = 1
        elif at is None or a != at:
            if at is not None:
                out.append(0)
            at = None
            continue
        if not ok:
            out.append(0)
            at = None
        elif b == 1:
            out.append(1)
            at = None
        else:
            at = b
    return out

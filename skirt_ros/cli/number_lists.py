"""Comma-separated number options (`--grid-factors 0.5,1,2`): each part and its value."""


def number_list(text):
    """Return [(part, value)] of a comma-separated list; value is NaN where part is no number."""
    out = []
    for part in text.split(','):
        try:
            value = float(part)
        except ValueError:
            value = float('nan')
        out.append((part.strip(), value))
    return out

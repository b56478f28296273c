"""A progress bar over the cases of a study, on stderr."""

import sys
import time


class CaseProgress:
    """
    Count finished cases and draw a one-line bar with the elapsed time.

    On a terminal the bar is redrawn in place; otherwise (a log file, CI) one line
    is written per finished case, so the log stays readable.
    """

    def __init__(self, total, title, stream=None, enabled=True):
        self.total, self.title = total, title
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.computed = self.cached = self.failed = 0
        self.last = ''
        self.t0 = time.perf_counter()

    @property
    def finished(self):
        """Count the cases finished: computed, cached or failed."""
        return self.computed + self.cached + self.failed

    def line(self):
        """Return the bar as text, e.g. 'oils [#####.....] 3/6 cases, 1 cached, 12 s'."""
        width = 24
        filled = int(width * self.finished / self.total) if self.total else width
        extra = f', {self.cached} cached' if self.cached else ''
        extra += f', {self.failed} failed' if self.failed else ''
        elapsed = time.perf_counter() - self.t0
        text = (f'{self.title} [{"#" * filled}{"." * (width - filled)}] '
                f'{self.finished}/{self.total} cases{extra}, {elapsed:.0f} s')
        return text + (f'  {self.last}' if self.last else '')

    def done(self, label, cached=False, failed=False):
        """Count one finished case and redraw."""
        if failed:
            self.failed += 1
        elif cached:
            self.cached += 1
        else:
            self.computed += 1
        self.last = label + (' (cached)' if cached else ' (failed)' if failed else '')
        if self.tty:
            self.refresh()
        elif self.enabled:
            self.stream.write(self.line() + '\n')
            self.stream.flush()

    def refresh(self):
        """Redraw the bar in place (terminal only), e.g. to advance the elapsed time."""
        if self.tty:
            self.stream.write('\r' + self.line() + '\x1b[K')
            self.stream.flush()

    def close(self):
        """End the bar's line."""
        if self.tty:
            self.refresh()
            self.stream.write('\n')
            self.stream.flush()

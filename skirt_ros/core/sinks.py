"""
Sinks: where each solver step and cycle summary goes (ROS, MCAP, Rerun, console, study).

The solver hands every StepResult and CycleSummary to a SinkList, which passes it to
each of its sinks in order. A sink has three methods, all optional (Sink does
nothing): on_step(result, stamp_ns, film), on_cycle(summary, stamp_ns) and close().
stamp_ns is the step's ROS time (the input sample's stamp), None without ROS.
film says whether this step's film fields go out: the SinkList decides it, once for
all sinks, so the film thinning lives here and nowhere else.
"""


class Sink:
    """A sink that does nothing: subclasses override what they consume."""

    def on_step(self, result, stamp_ns=None, film=True):
        """Take one StepResult; film: its film fields go out with it."""

    def on_cycle(self, summary, stamp_ns=None):
        """Take one CycleSummary."""

    def close(self):
        """Finish (a file's footer, a viewer); called once, after the last step."""


def film_is_valid(result):
    """Tell whether a step's film fields describe its crank angle (it converged)."""
    return bool(result.converged)


class SinkList(Sink):
    """
    Fan one solver's steps and cycles out to sinks; decides which steps carry the film.

    Every film_every_n_steps-th step carries its film fields (counting every step,
    so the thinning does not drift), unless film_valid(result) is false: a step that
    did not converge reports the last good state's figures, so its film is withheld
    (counted in films_withheld) while its scalars still go out.
    """

    def __init__(self, sinks=(), film_every_n_steps=1, film_valid=film_is_valid):
        """Hand steps to sinks (in order); see the class docstring for the film."""
        self.sinks = [s for s in sinks if s is not None]
        self.film_every_n_steps = film_every_n_steps
        self.film_valid = film_valid
        self.steps = 0
        self.films_withheld = 0

    @property
    def film_every_n_steps(self):
        """Send the film fields every this many steps (>= 1); may change between steps."""
        return self._film_every_n_steps

    @film_every_n_steps.setter
    def film_every_n_steps(self, n):
        n = int(n)
        if n < 1:
            raise ValueError(f'film_every_n_steps = {n}: must be an integer >= 1')
        self._film_every_n_steps = n

    def plan_film(self):
        """Count a step to come; True when its film is due (the one thinning rule)."""
        due = self.steps % self._film_every_n_steps == 0
        self.steps += 1
        return due

    def film_due(self, result, planned=None):
        """
        Tell whether a step's film fields go out: due by the thinning and valid.

        planned: plan_film's answer for this step, taken before it was solved (the node
        plans when it sends a step to the solver process, which then leaves the film out
        of the others); None: the step is counted now.
        """
        due = self.plan_film() if planned is None else planned
        valid = self.film_valid(result)   # asked for every step: a judge may count them
        if not due or result.film_thickness_m.size == 0:
            return False
        if not valid:
            self.films_withheld += 1
        return valid

    def on_step(self, result, stamp_ns=None, film=None, planned=None):
        """Give one step to every sink; film None: decide by film_due (with planned)."""
        if film is None:
            film = self.film_due(result, planned)
        for sink in self.sinks:
            sink.on_step(result, stamp_ns, film)

    def on_cycle(self, summary, stamp_ns=None):
        """Give one cycle summary to every sink."""
        for sink in self.sinks:
            sink.on_cycle(summary, stamp_ns)

    def close(self):
        """Close every sink, in order; the first error is raised after all are closed."""
        error = None
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as err:  # noqa: B902 the other sinks must still close
                error = error or err
        if error is not None:
            raise error


class MemorySink(Sink):
    """Keeps (stamp_ns, result) of every step and (stamp_ns, summary) of every cycle."""

    def __init__(self):
        """Start with no steps and no cycles."""
        self.steps = []
        self.cycles = []

    def on_step(self, result, stamp_ns=None, film=True):
        """Keep the step."""
        self.steps.append((stamp_ns, result))

    def on_cycle(self, summary, stamp_ns=None):
        """Keep the cycle summary."""
        self.cycles.append((stamp_ns, summary))

"""How fast samples are answered: a latency histogram and the driver's answer statistics."""
import math

__all__ = ['AnswerLatency', 'LatencyHistogram']


class LatencyHistogram:
    """Latencies in fixed 10 us bins up to `max_s` (beyond: the last bin), with percentiles.

    Parameters
    ----------
    max_s : float
        Upper edge of the histogram, s; longer latencies land in the last bin.
    """

    #: Bin width, s.
    BIN_S = 10e-6

    def __init__(self, max_s: float = 0.1) -> None:
        self.counts = [0] * (int(max_s / self.BIN_S) + 1)
        self.n = 0

    def add(self, latency_s: float) -> None:
        """Count one latency, s (negative ones in the first bin)."""
        i = min(max(int(latency_s / self.BIN_S), 0), len(self.counts) - 1)
        self.counts[i] += 1
        self.n += 1

    def percentile(self, q: float) -> float:
        """Upper edge of the bin holding the `q`-th percentile (0-100), s (NaN when empty)."""
        if self.n == 0:
            return math.nan
        rank = q / 100.0 * self.n
        acc = 0
        for i, c in enumerate(self.counts):
            acc += c
            if acc >= rank and c:
                return (i + 1) * self.BIN_S
        return len(self.counts) * self.BIN_S


class AnswerLatency:
    """The share of samples answered within one period, and latency percentiles.

    A sample is answered when its last command arrives; its latency runs from the sample's
    arrival to that command's.  The first `skip` answers (start-up) are left out; from then on
    every sample counts, answered or not (`counted`, once the next sample has arrived).  The
    share is taken over the larger of `counted` and the answers counted, so the newest sample,
    answered before the next one arrives, cannot lift it above 1.

    Parameters
    ----------
    period_s : float
        Sample period, s: an answer within it is on time.
    skip : int
        Answers left out of the statistics, samples.
    """

    def __init__(self, period_s: float, skip: int = 0) -> None:
        self.period_s = period_s
        self.skip = skip
        self.latency = LatencyHistogram()
        self.answered = 0                # samples answered by both sides
        self.on_time = 0                 # ... within one sample period (after `skip`)
        self.counted = 0                 # samples after the first `skip` answers
        self._samples = 0

    def sample(self) -> None:
        """A new sample arrived: the one before it counts, if the start-up is over."""
        if self._samples and self.answered > self.skip:
            self.counted += 1
        self._samples += 1

    def answer(self, latency_s: float) -> None:
        """A sample was answered `latency_s` after it arrived, s."""
        self.answered += 1
        if self.answered > self.skip:
            self.latency.add(latency_s)
            if latency_s <= self.period_s:
                self.on_time += 1

    def summary(self) -> dict:
        """``{'on_time_share', 'latency_p50_s', 'latency_p99_s', 'answered', 'counted'}``."""
        samples = max(self.counted, self.answered - self.skip)
        return {'on_time_share': self.on_time / samples if samples > 0 else math.nan,
                'latency_p50_s': self.latency.percentile(50),
                'latency_p99_s': self.latency.percentile(99),
                'answered': self.answered, 'counted': self.counted}

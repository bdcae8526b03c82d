"""Fast-path codec against cantools, side by side in one run: encode + decode of each cyclic frame.

    .venv/bin/python -m hil.lab.bench_codec [--repeat 15] [--number 2000]

Prints, per frame, the median over repeats of one encode + decode on each path and the ratio
fast / cantools (target: at most 1/3). Both paths do the same work: strict range checks, the E2E
CRC, decoding to physical values.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit

from enps_drivers.codec import Codec


def sample(fc) -> dict:
    """Mid-range values for every input signal (the value does not change the cost)."""
    values = {}
    for s in fc.spec.signals:
        if s.name not in fc.inputs:
            continue
        lo = s.minimum if s.minimum is not None else 0
        hi = s.maximum if s.maximum is not None else 0
        values[s.name] = round((lo + hi) / 2 / s.scale) * s.scale + 0.0 if s.scale != 1 \
            else int((lo + hi) // 2)
    return values


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--number", type=int, default=2000)
    args = parser.parse_args(argv)
    codec = Codec()
    worst = 0.0
    print(f"{'frame':<10} {'fast µs':>8} {'cantools µs':>12} {'ratio':>6}")
    for fc in codec.frames.values():
        if not fc.spec.cyclic:
            continue
        v = sample(fc)
        assert fc.encode(v) == fc.encode_cantools(v)

        def fast():
            fc.decode(fc.encode(v))

        def slow():
            fc.decode_cantools(fc.encode_cantools(v))

        # interleave the two so that machine noise hits both alike
        f_times, s_times = [], []
        for _ in range(args.repeat):
            f_times.append(timeit.timeit(fast, number=args.number) / args.number)
            s_times.append(timeit.timeit(slow, number=args.number) / args.number)
        f, s = statistics.median(f_times), statistics.median(s_times)
        worst = max(worst, f / s)
        print(f"{fc.name:<10} {f * 1e6:8.2f} {s * 1e6:12.2f} {f / s:6.3f}")
    print(f"worst ratio fast/cantools: {worst:.3f} (target <= 0.333)")
    return 0 if worst <= 1 / 3 else 1


if __name__ == "__main__":
    sys.exit(main())

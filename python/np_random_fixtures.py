"""Fixtures for crest-sim's `np_random` (numpy's legacy `RandomState`, issue 16 §1):
`crates/sim/tests/fixtures/np_random.json`.

    .venv/bin/python python/np_random_fixtures.py

Also MetaDrive's `get_np_random(seed)` (metadrive-simulator 0.4.3) for a few seeds: its
key and 10^4 `randint(0, 10000)` draws.

For each seed and method: 10^5 draws from a fresh `np.random.RandomState(seed)`, stored as the
FNV-1a 64 hash of their little-endian bytes (float64 or int64) plus the first 8 values, so the
fixture stays small. numpy 1.26.4 (the venv's pin).
"""

import json
import os

import numpy as np

N = 100_000
SEEDS = [0, 1, 1000, 123456789, 2**32 - 1]


def fnv(data: bytes) -> str:
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


def series(name, make):
    out = {}
    for seed in SEEDS:
        rs = np.random.RandomState(seed)
        v = np.asarray(make(rs))
        v = v.astype(np.float64) if v.dtype.kind == "f" else v.astype(np.int64)
        out[str(seed)] = {"fnv": fnv(v.tobytes()), "head": v[:8].tolist()}
    return name, out


P5 = [0.1, 0.3, 0.1, 0.1, 0.15, 0.15, 0.1]


def main():
    cases = [
        series("random_sample", lambda rs: rs.random_sample(N)),
        series("rand_scalar", lambda rs: [rs.rand() for _ in range(N)]),
        series("uniform_-3_5", lambda rs: rs.uniform(-3.0, 5.0, N)),
        series("uniform_scalar_2_7", lambda rs: [rs.uniform(2.0, 7.0) for _ in range(N)]),
        series("randint_0_20", lambda rs: rs.randint(0, 20, N)),
        series("randint_scalar_1000_1020", lambda rs: [rs.randint(1000, 1020) for _ in range(N)]),
        series("randint_-7_100000", lambda rs: rs.randint(-7, 100000, N)),
        series("randint_0_2^32", lambda rs: rs.randint(0, 2**32, N)),
        series("randint_0_2^40", lambda rs: rs.randint(0, 2**40, N)),
        series("choice_7", lambda rs: [rs.choice(7) for _ in range(N)]),
        series("choice_7_p", lambda rs: [rs.choice(7, p=P5) for _ in range(N)]),
        series("choice_7_p_array", lambda rs: rs.choice(7, size=N, p=P5)),
        series("choice_30_3_noreplace", lambda rs: np.concatenate([rs.choice(30, 3, replace=False) for _ in range(N // 3 + 1)])[:N]),
        series("permutation_10", lambda rs: np.concatenate([rs.permutation(10) for _ in range(N // 10)])),
        series("shuffle_list_13", lambda rs: np.concatenate([shuffled(rs, 13) for _ in range(N // 13 + 1)])[:N]),
        series("normal_0_1", lambda rs: rs.normal(0.0, 1.0, N)),
        series("normal_scalar_2_0.5", lambda rs: [rs.normal(2.0, 0.5) for _ in range(N)]),
        series("mixed", mixed),
    ]
    out = {"numpy": np.__version__, "n": N, "p": P5, "series": dict(cases), "metadrive": metadrive_seeds()}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates", "sim", "tests", "fixtures", "np_random.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print("wrote", os.path.normpath(path))


def metadrive_seeds():
    """MetaDrive's get_np_random(seed) (init_by_array of a SHA-512-derived key): the key and
    the hash of 10^4 randint(0, 10000) draws, per seed."""
    from metadrive.utils.random_utils import _int_list_from_bigint, get_np_random, hash_seed

    out = {}
    for seed in [0, 1, 5, 999, 1000, 1019, 2**32 + 7, 2**63 - 1]:
        rs = get_np_random(seed)
        v = np.array([rs.randint(0, 10000) for _ in range(10_000)], dtype=np.int64)
        out[str(seed)] = {"key": _int_list_from_bigint(hash_seed(seed)), "fnv": fnv(v.tobytes()), "head": v[:8].tolist()}
    return out


def shuffled(rs, n):
    x = list(range(n))
    rs.shuffle(x)
    return x


def mixed(rs):
    # Interleaved calls, as a map generator makes them: the normal's cached second value must
    # survive the other draws in between.
    out = []
    while len(out) < N:
        out.append(float(rs.randint(0, 5)))
        out.append(rs.normal())
        out.append(rs.uniform(1.0, 2.0))
        out.append(float(rs.choice(7, p=P5)))
        out.append(rs.rand())
    return np.array(out[:N])


if __name__ == "__main__":
    main()

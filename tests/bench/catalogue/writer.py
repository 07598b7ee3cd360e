"""A writer process of the concurrency test: ``python writer.py URL NAME COUNT`` adds COUNT
runs to the catalogue at URL, one transaction each, as a bench does at the end of each run."""

from __future__ import annotations

import sys

from bench.catalogue import Catalogue
from tests.bench.catalogue.synthetic import entry


def main(url: str, name: str, count: int) -> None:
    with Catalogue(url) as catalogue:
        for i in range(count):
            catalogue.add(entry(i, writer=name))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))

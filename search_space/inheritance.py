"""Which of a parent's blocks each block of a child corresponds to, for weight inheritance.

A mutation changes one thing: a value of one block, the input size or the head, or it
adds or removes one block. Blocks before the change keep their index; after an added or
removed block, the rest keep their place counted from the end. :func:`block_sources`
says, for each block of the child, the parent block it was copied from (or ``None`` for
an added block); the worker then copies every tensor of that block whose shape is
unchanged (a changed ``filters`` changes this block's projection and the next block's
expansion, not its depthwise convolution). The head is the head in both.

Pure and torch-free.
"""

from __future__ import annotations

from search_space.genome import Genome


def block_sources(parent: Genome, child: Genome) -> tuple[int | None, ...]:
    """For each block of ``child``, the index of the block of ``parent`` it descends from, or ``None``.

    The longest common prefix of equal blocks keeps its indices; the blocks after it are
    matched from the end (an added block, or the block after a removed one, is where the
    two counts meet). Blocks of equal-length genomes match one to one.
    """
    p, c = parent.blocks, child.blocks
    if len(p) == len(c):
        return tuple(range(len(c)))
    prefix = 0
    while prefix < min(len(p), len(c)) and p[prefix] == c[prefix]:
        prefix += 1
    shift = len(p) - len(c)
    sources: list[int | None] = []
    for j in range(len(c)):
        if j < prefix:
            sources.append(j)
            continue
        i = j + shift  # counted from the end; an added block's index falls before the prefix's end
        sources.append(i if prefix <= i < len(p) else None)
    return tuple(sources)

"""benchmarks.bench_heap: its samples come from this process, and its summary names the batches the memory grew at."""

from __future__ import annotations

from benchmarks import bench_heap


def test_a_sample_reads_this_processs_memory_and_heap():
    mallinfo = bench_heap._mallinfo()
    before = bench_heap.sample(mallinfo)
    block = bytearray(8 << 20)  # from the heap or an mmap'd block, depending on the allocator's settings
    after = bench_heap.sample(mallinfo)
    assert min(before.values()) > 0
    assert after["heap_in_use_kib"] + after["mmapped_kib"] - before["heap_in_use_kib"] - before["mmapped_kib"] >= 8000
    del block


def _step(rss_mib: int, heap_mib: int) -> dict[str, int]:
    return {"vm_rss_kib": rss_mib << 10, "rss_anon_kib": 0, "rss_file_kib": 0, "heap_kib": heap_mib << 10,
            "heap_in_use_kib": 100 << 10, "mmapped_kib": 0}


def test_the_summary_names_the_batches_after_which_memory_grew():
    record = {"n_train": 3, "n_val": 1, "train_dense": False, "val_dense": True,
              "epochs": [{"steps": [_step(700, 300), _step(700, 300), _step(710, 310)], "after_validation":
                          _step(710, 310)}]}
    lines = bench_heap.summary(record)
    assert lines[0] == "train 3 (per batch), val 1 (dense)"
    assert "after batches [2]" in lines[1] and "heap 300 -> 310 MiB" in lines[1] and "in use 100 -> 100" in lines[1]

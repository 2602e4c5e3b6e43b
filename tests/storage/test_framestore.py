"""The content-addressed frame store."""

import hashlib

import numpy as np

from rigcal.storage.framestore import FrameStore


def test_put_and_get_round_trip_keeps_bit_depth(tmp_path):
    store = FrameStore(root=tmp_path / "frames")
    image16 = (np.arange(12 * 10, dtype=np.uint16).reshape(12, 10) * 500)
    sha = store.put_image(image=image16)
    back = store.get_image(sha256=sha)
    assert back.dtype == np.uint16 and np.array_equal(back, image16)


def test_hash_names_the_content_and_duplicates_are_stored_once(tmp_path):
    store = FrameStore(root=tmp_path / "frames")
    data = b"not really a png"
    sha = store.put_bytes(data=data)
    assert sha == hashlib.sha256(data).hexdigest()
    assert store.put_bytes(data=data) == sha
    files = [p for p in (tmp_path / "frames").rglob("*") if p.is_file()]
    assert files == [store.path_for(sha256=sha)], "one file, no temporary left behind"

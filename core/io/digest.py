"""The SHA-256 of a file, read in 1 MiB blocks (model checks, batch manifests)."""

import hashlib

BLOCK_BYTES = 1 << 20


def sha256_of(path):
    """Hex SHA-256 (str, 64 characters) of the bytes of the file at ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(BLOCK_BYTES), b""):
            digest.update(block)
    return digest.hexdigest()

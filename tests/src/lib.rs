//! Integration tests of the binaries live in tests/tests/.

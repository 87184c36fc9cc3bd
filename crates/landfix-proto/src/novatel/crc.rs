//! NovAtel's 32-bit CRC (APN-030).
//!
//! Polynomial 0x04C11DB7 used reflected (0xEDB88320), **init 0, no final XOR** — so it is *not*
//! zlib's CRC-32 (which starts at 0xFFFFFFFF and inverts at the end). Check value for
//! `"123456789"` is 0x2DFD2D88. The `crc` crate's 16-way sliced table makes it fast enough for
//! the ≥ 300 MB/s framing target.

use crc::{Algorithm, Crc, Table};

/// The CRC parameters in CRC-catalogue form.
pub const NOVATEL_CRC32: Algorithm<u32> = Algorithm {
    width: 32,
    poly: 0x04C1_1DB7,
    init: 0,
    refin: true,
    refout: true,
    xorout: 0,
    check: 0x2DFD_2D88,
    residue: 0,
};

static CRC: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&NOVATEL_CRC32);

/// CRC of `data` (binary: sync through last body byte; ASCII: the bytes between `#` and `*`).
#[inline]
pub fn crc32(data: &[u8]) -> u32 {
    CRC.checksum(data)
}

/// The 8-line bitwise reference from APN-030, kept to cross-check the table implementation.
pub fn crc32_bitwise(data: &[u8]) -> u32 {
    let mut crc: u32 = 0;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_matches_apn030() {
        assert_eq!(crc32(b"123456789"), 0x2DFD_2D88);
        assert_eq!(crc32_bitwise(b"123456789"), 0x2DFD_2D88);
    }

    #[test]
    fn table_equals_bitwise_on_varied_input() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7919 % 251) as u8).collect();
        for len in [0, 1, 7, 15, 16, 17, 100, 1000] {
            assert_eq!(
                crc32(&data[..len]),
                crc32_bitwise(&data[..len]),
                "len {len}"
            );
        }
    }
}

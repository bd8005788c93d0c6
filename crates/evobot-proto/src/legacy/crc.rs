//! The firmware's frame checksum: CRC-16/UMTS.
//!
//! The firmware's `CRC16::calculateCRC16` (drivers/HC05/CRC16) is a
//! byte-wise table-driven CRC: `crc = (crc << 8) ^ table[((crc >> 8) ^ byte)
//! & 0xFF]` with `crc` starting at 0, no final XOR and no bit reflection. Its
//! table entry 1 is `0x8005`, so the generator is x^16 + x^15 + x^2 + 1
//! processed most significant bit first. That is exactly the catalogued
//! CRC-16/UMTS (also known as CRC-16/BUYPASS): width 16, poly 0x8005, init 0,
//! refin = refout = false, xorout 0, check value 0xFEE8. The tests of this
//! module rebuild the firmware's table from the polynomial and compare it
//! entry by entry with the one the `crc` crate uses.

use crc::{CRC_16_UMTS, Crc};

/// The CRC engine, built once at compile time (a 256-entry table).
const ENGINE: Crc<u16> = Crc::<u16>::new(&CRC_16_UMTS);

/// CRC-16/UMTS of `bytes`, as the firmware's `calculateCRC16` computes it
/// over a frame's payload (every byte from the first one through the
/// closing `\n\r`).
///
/// ```
/// use evobot_proto::legacy::crc16;
/// assert_eq!(crc16(b"123456789"), 0xFEE8);
/// assert_eq!(crc16(b"EBOTDEMO\n\r"), 0x730B);
/// ```
pub fn crc16(bytes: &[u8]) -> u16 {
    ENGINE.checksum(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bit-at-a-time reimplementation of the firmware's algorithm, written
    /// from its description (MSB first, poly 0x8005, init 0).
    fn bitwise(bytes: &[u8]) -> u16 {
        let mut crc: u16 = 0;
        for &b in bytes {
            crc ^= u16::from(b) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ 0x8005
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    #[test]
    fn check_values() {
        assert_eq!(crc16(b"123456789"), 0xFEE8);
        assert_eq!(crc16(b"EBOTDEMO\n\r"), 0x730B);
        assert_eq!(crc16(b""), 0);
    }

    #[test]
    fn table_matches_firmware() {
        // The firmware's table entry i is the CRC of the single byte i; a few
        // of its entries (crc16table[] in CRC16.cpp) for spot checks.
        let firmware = [
            (0usize, 0x0000u16),
            (1, 0x8005),
            (2, 0x800F),
            (3, 0x000A),
            (8, 0x8033),
            (64, 0x8183),
            (128, 0x8303),
            (254, 0x8207),
            (255, 0x0202),
        ];
        for (i, v) in firmware {
            assert_eq!(crc16(&[i as u8]), v, "entry {i}");
        }
        for i in 0..=255u8 {
            assert_eq!(crc16(&[i]), bitwise(&[i]));
        }
    }

    #[test]
    fn crate_matches_bitwise_reference() {
        let mut state: u32 = 12345;
        let mut data = Vec::new();
        for len in 0..300 {
            assert_eq!(crc16(&data), bitwise(&data), "length {len}");
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            data.push((state >> 16) as u8);
        }
    }
}

//! Tests of the arrival sidecar reader (moved intact from `sidecar.rs`).

use super::*;

#[test]
fn rows_cover_the_file_and_late_rows_are_held() {
    let text = "# comment\nt_meas_s,t_arrival_s,offset_bytes,len_bytes\n0.1,0.2,3,4\n0.2,0.19,7,4\n0.3,0.4,11,2\n";
    let s = parse(text, 20, "x").unwrap();
    let spans: Vec<_> = s
        .reads
        .iter()
        .map(|r| (r.start, r.end, r.t_arrival_ns))
        .collect();
    assert_eq!(
        spans,
        vec![
            (0, 7, 200_000_000),
            (7, 11, 200_000_000),
            (11, 20, 400_000_000)
        ]
    );
    assert_eq!(s.held_back, 1);
    assert_eq!(
        default_path(Path::new("/d/kvh.bin")),
        Path::new("/d/kvh.arrivals.csv")
    );
}

#[test]
fn candump_lines_are_their_own_reads() {
    let log = b"(0000000001.500000) can0 0B4#00\njunk\n(1.25) can0 0B4#01\n(2.000000001) x";
    let mut r = CandumpReads::new(&log[..], log.len());
    let mut got = Vec::new();
    while let Some(x) = r.next_read().unwrap() {
        got.push((x.start, x.end, x.t_arrival_ns));
    }
    // The unstamped line takes the previous stamp, the one stepping back is held; every
    // byte is in exactly one read.
    assert_eq!(
        got,
        vec![
            (0, 32, 1_500_000_000),
            (32, 37, 1_500_000_000),
            (37, 56, 1_500_000_000),
            (56, 71, 2_000_000_001)
        ]
    );
    assert_eq!(r.held_back(), 1);
    assert_eq!(candump_stamp_ns(b"(12345678901.0)"), None);
    assert_eq!(candump_stamp_ns(b"(1.x)"), None);
    assert_eq!(candump_stamp_ns(b" (7)"), Some(7_000_000_000));
    // A line with no end is cut at the piece limit, not held whole.
    let long = vec![b'a'; MAX_PIECE_BYTES + 10];
    let mut r = CandumpReads::new(&long[..], long.len());
    let a = r.next_read().unwrap().unwrap();
    let b = r.next_read().unwrap().unwrap();
    assert_eq!((a.end, b.end), (MAX_PIECE_BYTES, MAX_PIECE_BYTES + 10));
    assert!(r.next_read().unwrap().is_none());
}

/// Every read and error of a sidecar through `Reads`, and its held-back count.
fn all_reads<R: std::io::BufRead>(input: R, len: usize) -> Result<(Vec<Read>, u64), String> {
    let mut r = Reads::new(input, len, "s").map_err(|e| e.to_string())?;
    let mut got = Vec::new();
    while let Some(x) = r.next_read().map_err(|e| e.to_string())? {
        got.push(x);
    }
    Ok((got, r.held_back()))
}

#[test]
fn plain_rows_read_in_place_agree_with_the_general_path() {
    // A one-byte buffer never holds a whole line: every row takes the general path. Random
    // sidecars of plain and odd rows (spaces, CR, comments, signs, exponents, long and
    // empty numbers, other bytes) must give the same reads, counts and errors both ways.
    let tokens: [&str; 24] = [
        "0",
        "7",
        "12",
        "3.25",
        "0.0005",
        ".5",
        "5.",
        ".",
        "1e-3",
        "+4",
        "-0",
        "00012",
        "123456789012345678901",
        "0.12345678901234567890",
        "18446744073709551616",
        "x",
        " ",
        "\t",
        "\r",
        "#",
        "\u{e9}",
        "",
        ",",
        "9007199254740993",
    ];
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move |n: usize| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % n as u64) as usize
    };
    let (mut plain, mut failed) = (0, 0);
    for case in 0..3000 {
        let mut text = String::from("offset_bytes,len_bytes,t_arrival_s\n");
        let (mut off, mut t) = (0usize, 0.0f64);
        for _ in 0..next(12) {
            if next(4) == 0 {
                // An odd row: random tokens.
                for _ in 0..next(6) {
                    text.push_str(tokens[next(tokens.len())]);
                }
            } else {
                off += next(9);
                t += next(3000) as f64 * 1e-4;
                text.push_str(&format!("{off},4,{t}"));
                if next(8) == 0 {
                    text.push('\r');
                }
            }
            text.push('\n');
        }
        let len = off + next(20);
        let general = all_reads(std::io::BufReader::with_capacity(1, text.as_bytes()), len);
        let in_place = all_reads(text.as_bytes(), len);
        assert_eq!(general, in_place, "case {case}: {text:?}");
        if in_place.is_ok() {
            plain += 1
        } else {
            failed += 1
        }
    }
    // Both outcomes are exercised.
    println!("{plain} sidecars read, {failed} failed, the same both ways");
    assert!(plain > 500 && failed > 500, "{plain} read, {failed} failed");
}

#[test]
fn hostile_sidecars_are_errors_naming_the_line() {
    for (text, want) in [
        ("", "empty"),
        ("a,b\n", "no `offset_bytes`"),
        ("offset_bytes,t_arrival_s\nx,1\n", "line 2"),
        ("offset_bytes,t_arrival_s\n0,nan\n", "not in"),
        ("offset_bytes,t_arrival_s\n0,-1\n", "not in"),
        ("offset_bytes,t_arrival_s\n99,1\n", "beyond"),
        ("offset_bytes,t_arrival_s\n5,1\n4,2\n", "line 3"),
        ("offset_bytes,t_arrival_s\n5\n", "line 2"),
    ] {
        let e = parse(text, 10, "s").unwrap_err().to_string();
        assert!(e.contains(want), "{text:?}: {e}");
    }
}

/// `w / 10^k` written as a decimal (`k` digits after the point).
fn decimal(w: u64, k: usize) -> String {
    let d = format!("{w:0>width$}", width = k + 1);
    let (int, frac) = d.split_at(d.len() - k);
    if k == 0 {
        int.to_string()
    } else {
        format!("{int}.{frac}")
    }
}

#[test]
fn digits_read_in_place_are_the_parsed_f64() {
    // `digits_f64` may decline (then `str::parse` reads the field), but what it answers must be
    // `str::parse`'s double, bit for bit: random decimals of 1 to 19 digits with the point
    // anywhere (mostly below 1e10, the sidecars' range), and exact ties between two
    // neighbouring doubles, which must go to the even one.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let (mut long, mut long_answered) = (0u64, 0u64);
    for _ in 0..400_000 {
        let n = 1 + (next() % 19) as usize;
        let w = next() % 10u64.pow(n as u32);
        let k = (next() % 20) as usize;
        let k = if next() % 4 == 0 {
            k
        } else {
            k.max(n.saturating_sub(10))
        };
        let want: f64 = decimal(w, k).parse().unwrap();
        let got = digits_f64(w, k);
        if let Some(v) = got {
            assert_eq!(v.to_bits(), want.to_bits(), "{}", decimal(w, k));
        }
        if w > 1 << 53 {
            long += 1;
            long_answered += u64::from(got.is_some());
        }
    }
    // The checked path answers most long ones (it declines below 2^-11 and from 2^53 up).
    println!("digits_f64 answered {long_answered} of {long} decimals longer than 2^53");
    assert!(long_answered * 2 > long, "{long_answered} of {long}");
    // Ties: in [2^(52-j), 2^(53-j)) doubles are 2^-j apart; (2^53 + 2r + 1) / 2^(j+1) is the
    // midpoint of two of them, 5^(j+1) (2^53 + 2r + 1) / 10^(j+1) exactly.
    for j in 0..4u32 {
        for _ in 0..2000 {
            let r = 1 + next() % (1 << 51);
            let w = ((1u64 << 53) + 2 * r + 1) * 5u64.pow(j + 1);
            let k = j as usize + 1;
            let want: f64 = decimal(w, k).parse().unwrap();
            let got = digits_f64(w, k).expect("a tie is decided");
            assert_eq!(got.to_bits(), want.to_bits(), "{}", decimal(w, k));
            assert_eq!(got.to_bits() % 2, 0, "ties go to even");
        }
    }
}

//! A small reader for NumPy `.npy` files (format versions 1–3), enough for comma2k19's logs.
//!
//! Layout (NumPy NEP 1): magic `\x93NUMPY`, major and minor version bytes, a little-endian header
//! length (u16 for v1, u32 for v2/v3), then an ASCII Python dict literal such as
//! `{'descr': '<f8', 'fortran_order': False, 'shape': (4974, 1), }`, then the raw array bytes.
//! We support little-endian `f8`/`f4`/`i8`/`i4`/`u1` and fixed-width byte strings `|S<n>`, in C or
//! Fortran order (Fortran-order arrays are transposed into C order on reading; some comma2k19 IMU
//! files are stored that way); anything else is a clear error rather than a guess.

use crate::DatasetError;

/// Element storage of an array.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyData {
    /// Floating point (f4 widened to f64).
    F64(Vec<f64>),
    /// Signed integers (i4 widened).
    I64(Vec<i64>),
    /// Fixed-width byte strings (`|S<n>`), `item_size` bytes each, concatenated.
    Bytes {
        /// Bytes per element.
        item_size: usize,
        /// All elements back to back.
        data: Vec<u8>,
    },
}

/// A decoded array.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Shape, outermost first (C order).
    pub shape: Vec<usize>,
    /// Elements in C order.
    pub data: NpyData,
}

impl NpyArray {
    /// Number of rows (first dimension; 1 for a scalar).
    pub fn rows(&self) -> usize {
        self.shape.first().copied().unwrap_or(1)
    }

    /// Number of columns: product of all dimensions after the first (1 for a 1-D array).
    pub fn cols(&self) -> usize {
        self.shape.iter().skip(1).product::<usize>().max(1)
    }

    /// The elements as f64 (integers converted), or an error for byte strings.
    pub fn as_f64(&self) -> Result<Vec<f64>, DatasetError> {
        match &self.data {
            NpyData::F64(v) => Ok(v.clone()),
            NpyData::I64(v) => Ok(v.iter().map(|&x| x as f64).collect()),
            NpyData::Bytes { .. } => Err(DatasetError::Format(
                "npy: byte-string array used as numbers".into(),
            )),
        }
    }

    /// Row `i` of a numeric array as f64 values.
    pub fn row_f64(&self, i: usize) -> Option<Vec<f64>> {
        let c = self.cols();
        match &self.data {
            NpyData::F64(v) => v.get(i * c..(i + 1) * c).map(<[f64]>::to_vec),
            NpyData::I64(v) => v
                .get(i * c..(i + 1) * c)
                .map(|r| r.iter().map(|&x| x as f64).collect()),
            NpyData::Bytes { .. } => None,
        }
    }
}

/// Parse an `.npy` byte buffer.
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, DatasetError> {
    let err = |m: &str| DatasetError::Format(format!("npy: {m}"));
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(err("bad magic"));
    }
    let major = bytes[6];
    let (hlen, hstart) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(err("truncated header length"));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(err(&format!("unsupported version {v}"))),
    };
    let header_bytes = bytes
        .get(hstart..hstart + hlen)
        .ok_or_else(|| err("truncated header"))?;
    let header = std::str::from_utf8(header_bytes).map_err(|_| err("header is not text"))?;
    let descr = dict_value(header, "descr").ok_or_else(|| err("no descr"))?;
    let descr = descr.trim().trim_matches(|c| c == '\'' || c == '"');
    let fortran = dict_value(header, "fortran_order").ok_or_else(|| err("no fortran_order"))?;
    let fortran = match fortran.trim() {
        "False" => false,
        "True" => true,
        _ => return Err(err("bad fortran_order")),
    };
    let shape_txt = dict_value(header, "shape").ok_or_else(|| err("no shape"))?;
    let shape = parse_shape(shape_txt).ok_or_else(|| err("bad shape"))?;
    let count: usize = shape.iter().product();
    let body = &bytes[hstart + hlen..];

    let (order, kind, size) =
        split_descr(descr).ok_or_else(|| err(&format!("unsupported dtype {descr}")))?;
    if order == '>' {
        return Err(err("big-endian arrays not supported"));
    }
    let need = count
        .checked_mul(size)
        .ok_or_else(|| err("shape overflow"))?;
    if body.len() < need {
        return Err(err(&format!(
            "body has {} bytes, shape needs {need}",
            body.len()
        )));
    }
    let body = &body[..need];
    let reordered;
    let body = if fortran && shape.len() > 1 {
        reordered = fortran_to_c(body, &shape, size);
        &reordered[..]
    } else {
        body
    };
    let data = match (kind, size) {
        ('f', 8) => NpyData::F64(
            body.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                .collect(),
        ),
        ('f', 4) => NpyData::F64(
            body.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap_or([0; 4])) as f64)
                .collect(),
        ),
        ('i', 8) => NpyData::I64(
            body.chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                .collect(),
        ),
        ('i', 4) => NpyData::I64(
            body.chunks_exact(4)
                .map(|c| i32::from_le_bytes(c.try_into().unwrap_or([0; 4])) as i64)
                .collect(),
        ),
        ('u', 1) => NpyData::I64(body.iter().map(|&b| b as i64).collect()),
        ('S', n) => NpyData::Bytes {
            item_size: n,
            data: body.to_vec(),
        },
        _ => return Err(err(&format!("unsupported dtype {descr}"))),
    };
    Ok(NpyArray { shape, data })
}

/// Read and parse an `.npy` file (the comma2k19 files have no extension).
pub fn read_npy(path: &std::path::Path) -> Result<NpyArray, DatasetError> {
    let bytes = std::fs::read(path).map_err(|e| DatasetError::io(path, e))?;
    parse_npy(&bytes).map_err(|e| DatasetError::Format(format!("{}: {e}", path.display())))
}

/// Reorder column-major element bytes into row-major.
fn fortran_to_c(body: &[u8], shape: &[usize], size: usize) -> Vec<u8> {
    let count: usize = shape.iter().product();
    let mut out = vec![0u8; body.len()];
    let mut idx = vec![0usize; shape.len()];
    for c_pos in 0..count {
        // Fortran offset of the multi-index: first index varies fastest.
        let mut f_pos = 0;
        let mut stride = 1;
        for (d, &i) in idx.iter().enumerate() {
            f_pos += i * stride;
            stride *= shape[d];
        }
        out[c_pos * size..(c_pos + 1) * size]
            .copy_from_slice(&body[f_pos * size..(f_pos + 1) * size]);
        // Advance the C-order multi-index (last index fastest).
        for d in (0..shape.len()).rev() {
            idx[d] += 1;
            if idx[d] < shape[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    out
}

/// `'<f8'` → ('<', 'f', 8); `'|S8'` → ('|', 'S', 8).
fn split_descr(d: &str) -> Option<(char, char, usize)> {
    let mut it = d.chars();
    let order = it.next()?;
    if !matches!(order, '<' | '>' | '|' | '=') {
        return None;
    }
    let kind = it.next()?;
    let size: usize = it.as_str().parse().ok()?;
    Some((order, kind, size))
}

/// The raw text of `'key': VALUE` in a Python dict literal (VALUE ends at the next top-level comma).
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pat1 = format!("'{key}'");
    let pat2 = format!("\"{key}\"");
    let pos = header.find(&pat1).or_else(|| header.find(&pat2))? + pat1.len();
    let rest = header[pos..].trim_start().strip_prefix(':')?;
    let mut depth = 0i32;
    for (i, c) in rest.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' | '}' if depth == 0 => return Some(&rest[..i]),
            _ => {}
        }
    }
    None
}

/// `(4974, 1)` → [4974, 1]; `(1200,)` → [1200]; `()` → [].
fn parse_shape(s: &str) -> Option<Vec<usize>> {
    let inner = s.trim().strip_prefix('(')?.strip_suffix(')')?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn make(descr: &str, shape: &str, body: &[u8]) -> Vec<u8> {
        make_o(descr, "False", shape, body)
    }

    fn make_o(descr: &str, order: &str, shape: &str, body: &[u8]) -> Vec<u8> {
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut v = b"\x93NUMPY\x01\x00".to_vec();
        v.extend_from_slice(&(h.len() as u16).to_le_bytes());
        v.extend_from_slice(h.as_bytes());
        v.extend_from_slice(body);
        v
    }

    #[test]
    fn f8_two_d() {
        let body: Vec<u8> = [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let a = parse_npy(&make("<f8", "(3, 2)", &body)).unwrap();
        assert_eq!(a.shape, vec![3, 2]);
        assert_eq!(a.row_f64(2).unwrap(), vec![5.0, 6.0]);
        assert_eq!(a.rows(), 3);
        assert_eq!(a.cols(), 2);
    }

    #[test]
    fn fortran_order_is_transposed() {
        // [[1, 2], [3, 4], [5, 6]] stored column-major: 1 3 5 2 4 6.
        let body: Vec<u8> = [1.0f64, 3.0, 5.0, 2.0, 4.0, 6.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let a = parse_npy(&make_o("<f8", "True", "(3, 2)", &body)).unwrap();
        assert_eq!(a.as_f64().unwrap(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn bytes_and_ints() {
        let a = parse_npy(&make("|S2", "(2,)", b"abcd")).unwrap();
        assert_eq!(
            a.data,
            NpyData::Bytes {
                item_size: 2,
                data: b"abcd".to_vec()
            }
        );
        let body: Vec<u8> = [-5i64, 7].iter().flat_map(|x| x.to_le_bytes()).collect();
        let a = parse_npy(&make("<i8", "(2,)", &body)).unwrap();
        assert_eq!(a.as_f64().unwrap(), vec![-5.0, 7.0]);
    }

    #[test]
    fn corrupt_inputs_are_errors() {
        assert!(parse_npy(b"garbage").is_err());
        let body: Vec<u8> = [1.0f64].iter().flat_map(|x| x.to_le_bytes()).collect();
        // Shape says 3 elements, body has 1.
        assert!(parse_npy(&make("<f8", "(3,)", &body)).is_err());
        assert!(parse_npy(&make(">f8", "(1,)", &body)).is_err());
        assert!(parse_npy(&make("<c16", "(1,)", &body)).is_err());
        let mut trunc = make("<f8", "(1,)", &body);
        trunc.truncate(20);
        assert!(parse_npy(&trunc).is_err());
    }
}

//! ParaView data collection (`.pvd`): the small XML index that lists the `.vtu` snapshots of a
//! run with their times, so ParaView (and meshio/VTK readers) play it as a time series.
//!
//! ```xml
//! <?xml version="1.0"?>
//! <VTKFile type="Collection" version="0.1" byte_order="LittleEndian">
//!   <Collection>
//!     <DataSet timestep="0" group="" part="0" file="run_0000.vtu"/>
//!   </Collection>
//! </VTKFile>
//! ```

use std::io::Write;
use std::path::Path;

use super::{write_atomic, OutputError};

/// Escape the five XML special characters of an attribute value.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Write (atomically, via `<path>.tmp`) a `.pvd` collection listing `(time, file)` entries;
/// `file` is relative to the folder of `path`. Times are written in Rust's shortest
/// round-trip decimal form, so they parse back to the same f64.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), OutputError> {
    write_atomic(path, |w| {
        let mut s = String::with_capacity(128 + 80 * entries.len());
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str(
            "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in entries {
            s.push_str(&format!(
                "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                xml_escape(f)
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        w.write_all(s.as_bytes())
            .map_err(|e| OutputError::io(path, "write", e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_lists_entries() {
        assert_eq!(xml_escape("a&b\"<c>'"), "a&amp;b&quot;&lt;c&gt;&apos;");
        let dir = std::env::temp_dir().join(format!("lahar_pvd_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("r.pvd");
        write_pvd(
            &p,
            &[(0.0, "r_0000.vtu".into()), (0.1, "r_0001.vtu".into())],
        )
        .unwrap();
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(
            s.contains("timestep=\"0\" group=\"\" part=\"0\" file=\"r_0000.vtu\""),
            "{s}"
        );
        assert!(s.contains("timestep=\"0.1\""), "{s}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

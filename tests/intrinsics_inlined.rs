//! Every AVX / AVX2 / AVX-512 / FMA intrinsic of the lane kernels is inlined into the
//! kernels of the optimised `lahar` binary.
//!
//! An intrinsic is inlined only into a function compiled with its target features. The
//! lane kernels are `#[target_feature]` functions whose helpers are `#[inline(always)]`; a
//! closure among those helpers (e.g. `std::array::from_fn(|g| …)`) is a function of its own
//! *without* the caller's features, and where LLVM does not inline it, every intrinsic in
//! it becomes an out-of-line call. That is not a wrong result, only a slow one: it made the
//! two-phase step 2.3× slower at 50k cells (commit e107d1f), after an unrelated change had
//! moved LLVM's inlining decisions. This test reads the ELF symbol table of the binary and
//! fails on any function symbol of `core::core_arch::x86::{avx, avx2, avx512*, fma}` (the
//! debug information names inlined functions too, so a plain string search cannot tell).

/// Function symbols (mangled names) of the ELF64 little-endian file `bytes`, or why not.
#[cfg(all(target_os = "linux", target_arch = "x86_64"))]
fn elf_function_symbols(bytes: &[u8]) -> Result<Vec<String>, String> {
    let u16_at = |o: usize| -> Result<u16, String> {
        let b = bytes
            .get(o..o + 2)
            .ok_or(format!("truncated at byte {o}"))?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    };
    let u32_at = |o: usize| -> Result<u32, String> {
        let b = bytes
            .get(o..o + 4)
            .ok_or(format!("truncated at byte {o}"))?;
        Ok(u32::from_le_bytes(b.try_into().unwrap()))
    };
    let u64_at = |o: usize| -> Result<u64, String> {
        let b = bytes
            .get(o..o + 8)
            .ok_or(format!("truncated at byte {o}"))?;
        Ok(u64::from_le_bytes(b.try_into().unwrap()))
    };
    if bytes.get(0..4) != Some(b"\x7fELF".as_slice()) || bytes.get(4) != Some(&2) {
        return Err("not an ELF64 file".into());
    }
    let shoff = u64_at(0x28)? as usize;
    let shentsize = u16_at(0x3a)? as usize;
    let shnum = u16_at(0x3c)? as usize;
    let section = |i: usize| shoff + i * shentsize;
    let mut names = Vec::new();
    for i in 0..shnum {
        let sh = section(i);
        if u32_at(sh + 4)? != 2 {
            continue; // not SHT_SYMTAB
        }
        let (off, size) = (u64_at(sh + 0x18)? as usize, u64_at(sh + 0x20)? as usize);
        let entsize = (u64_at(sh + 0x38)? as usize).max(24);
        let strtab = section(u32_at(sh + 0x28)? as usize);
        let (str_off, str_size) = (
            u64_at(strtab + 0x18)? as usize,
            u64_at(strtab + 0x20)? as usize,
        );
        let strings = bytes
            .get(str_off..str_off + str_size)
            .ok_or("string table out of the file")?;
        for s in (off..off + size).step_by(entsize) {
            let info = *bytes.get(s + 4).ok_or("symbol out of the file")?;
            if info & 0xf != 2 {
                continue; // not STT_FUNC
            }
            let name = u32_at(s)? as usize;
            let tail = strings
                .get(name..)
                .ok_or("symbol name out of the string table")?;
            let end = tail.iter().position(|&b| b == 0).unwrap_or(tail.len());
            names.push(String::from_utf8_lossy(&tail[..end]).into_owned());
        }
    }
    if names.is_empty() {
        return Err("no symbol table (stripped binary?)".into());
    }
    Ok(names)
}

#[cfg(all(target_os = "linux", target_arch = "x86_64"))]
#[test]
fn no_vector_intrinsic_is_left_out_of_line() {
    if cfg!(debug_assertions) {
        // an unoptimised build inlines nothing: nothing to check
        println!("SKIPPED: not an optimised build (run `cargo test --release`)");
        return;
    }
    let exe = env!("CARGO_BIN_EXE_lahar");
    let bytes = std::fs::read(exe).unwrap_or_else(|e| panic!("{exe}: {e}"));
    let symbols = elf_function_symbols(&bytes).unwrap_or_else(|e| panic!("{exe}: {e}"));
    // mangled module paths: core::core_arch::x86::{avx, avx2, avx512f, avx512vl, …, fma}
    let out_of_line: Vec<&String> = symbols
        .iter()
        .filter(|s| {
            s.contains("core9core_arch3x86")
                && ["3avx", "4avx2", "7avx512", "8avx512", "9avx512", "3fma"]
                    .iter()
                    .any(|m| s.contains(m))
        })
        .collect();
    println!(
        "{exe}: {} function symbols, {} vector intrinsics out of line",
        symbols.len(),
        out_of_line.len()
    );
    assert!(
        out_of_line.is_empty(),
        "vector intrinsics compiled out of line (a closure in a lane kernel?): {out_of_line:#?}"
    );
}

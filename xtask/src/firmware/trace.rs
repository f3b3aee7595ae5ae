//! The library-call trace of the golden image: QEMU's execution log, read against the
//! ELF's function symbols, counts the calls into `libm` and soft-float functions made
//! inside each tick bracketed by the probe markers.

use std::collections::BTreeMap;
use std::fs;
use std::process::Command;

use super::elf::elf_functions;
use super::{Figures, QEMU, Result, elf_path, firmware_dir, runner_command};

/// Which functions count as library calls in the trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum CallKind {
    Libm,
    SoftDouble,
    ProbeBegin,
    ProbeEnd,
}

pub(super) fn call_kind(name: &str) -> Option<CallKind> {
    match name {
        "kestrel_probe_begin" => Some(CallKind::ProbeBegin),
        "kestrel_probe_end" => Some(CallKind::ProbeEnd),
        // Legacy (`_ZN4libm...`) or v0 (`..4libm4math..`) mangling of the libm crate.
        n if n.starts_with("_ZN4libm") || n.contains("4libm4math") => Some(CallKind::Libm),
        // The EABI entry points the compiler calls for f64 arithmetic and conversions;
        // the `__muldf3`-style bodies behind them are not counted twice.
        n if n.starts_with("__aeabi_d")
            || matches!(
                n,
                "__aeabi_f2d" | "__aeabi_i2d" | "__aeabi_ui2d" | "__aeabi_l2d" | "__aeabi_ul2d"
            ) =>
        {
            Some(CallKind::SoftDouble)
        }
        _ => None,
    }
}

/// Runs `image` again with the host argument `trace` (it then replays only a few ticks,
/// bracketing some with the probe markers) under QEMU's `-d exec,nochain` trace, and counts
/// for every `PROBE` region the entries into libm and soft-double functions.
///
/// The trace logs every translation block *before* it runs. Under `-icount` a block can be
/// abandoned before its first instruction (instruction budget refill) and started again,
/// which logs the same PC twice in a row; nothing else can run in between, and a function
/// entry is never its own loop head, so repeated entries of one PC count once.
pub(super) fn trace_calls(image: &str, profile: &str) -> Result<Figures> {
    let elf_file = elf_path(image, profile);
    let elf =
        fs::read(&elf_file).map_err(|e| format!("cannot read {}: {e}", elf_file.display()))?;
    let mut entries: BTreeMap<u32, (CallKind, String)> = BTreeMap::new();
    // Every function by start address (Thumb addresses carry bit 0; the trace shows the
    // even PC), for the per-function instruction profile.
    let mut functions: BTreeMap<u32, (u32, String)> = BTreeMap::new();
    for sym in elf_functions(&elf)? {
        if let Some(kind) = call_kind(&sym.name) {
            entries.insert(sym.value & !1, (kind, sym.name.clone()));
        }
        functions.insert(sym.value & !1, (sym.size, sym.name));
    }
    let function_at = |pc: u32| -> String {
        match functions.range(..=pc).next_back() {
            Some((start, (size, name))) if pc < start + size.max(&1) => short_name(name),
            _ => format!("{pc:#x}"),
        }
    };
    if !entries.values().any(|(k, _)| *k == CallKind::ProbeBegin)
        || !entries.values().any(|(k, _)| *k == CallKind::ProbeEnd)
    {
        return Err(format!(
            "{image}: probe marker functions missing from the ELF"
        ));
    }
    let log = firmware_dir().join("target").join(format!("{image}.trace"));
    let mut words = runner_command()?;
    let program = words.remove(0);
    let semihosting = words
        .iter()
        .position(|w| w == "-semihosting-config")
        .and_then(|i| words.get_mut(i + 1))
        .ok_or("the runner has no `-semihosting-config` option")?;
    semihosting.push_str(",arg=");
    semihosting.push_str(image);
    semihosting.push_str(",arg=trace");
    let mut c = Command::new(program);
    // The runner ends with `-kernel`: the ELF comes first, the trace options after it.
    c.args(&words)
        .arg(&elf_file)
        .args(["-d", "in_asm,exec,nochain", "-D"])
        .arg(&log)
        .current_dir(firmware_dir());
    eprintln!(
        "$ {QEMU} ... {} -d exec,nochain (host argument `trace`)",
        elf_file.display()
    );
    let what = format!("traced `{image}` in {QEMU}");
    let out = super::deadline::output_within(&mut c, super::deadline::limit()?, &what)?;
    if !out.status.success() {
        return Err(format!("traced run of `{image}` failed: {}", out.status));
    }
    let names: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.strip_prefix("PROBE ").map(|n| n.trim().to_string()))
        .collect();
    let text =
        fs::read_to_string(&log).map_err(|e| format!("cannot read {}: {e}", log.display()))?;
    let _ = fs::remove_file(&log);

    let mut regions: Vec<BTreeMap<String, (CallKind, u64)>> = Vec::new();
    let mut open: Option<BTreeMap<String, (CallKind, u64)>> = None;
    // Instructions per function inside each region, from the block sizes of `in_asm`.
    let mut profiles: Vec<BTreeMap<String, u64>> = Vec::new();
    let mut profile: BTreeMap<String, u64> = BTreeMap::new();
    // Host code pointer of a translated block -> its guest instruction count. A block is
    // logged by `in_asm` when translated, just before its first `Trace` line.
    let mut block_sizes: BTreeMap<String, u64> = BTreeMap::new();
    let mut translating: Option<u64> = None;
    let mut previous_pc = None;
    for line in text.lines() {
        if line.starts_with("IN:") {
            translating = Some(0);
            continue;
        }
        if line.starts_with("0x") && line.contains(":  ") {
            if let Some(n) = translating.as_mut() {
                *n += 1;
            }
            continue;
        }
        let Some(pc) = trace_pc(line) else { continue };
        let host = line.split_whitespace().nth(2).unwrap_or("").to_string();
        if let Some(n) = translating.take() {
            block_sizes.insert(host.clone(), n);
        }
        let repeated = previous_pc == Some(pc);
        previous_pc = Some(pc);
        if repeated {
            continue;
        }
        if open.is_some() {
            let n = block_sizes.get(&host).copied().unwrap_or(0);
            *profile.entry(function_at(pc)).or_insert(0) += n;
        }
        let Some((kind, name)) = entries.get(&pc) else {
            continue;
        };
        match (kind, open.as_mut()) {
            (CallKind::ProbeBegin, None) => {
                open = Some(BTreeMap::new());
                profile.clear();
            }
            (CallKind::ProbeBegin, Some(_)) => {
                return Err("nested probe regions in the trace".into());
            }
            (CallKind::ProbeEnd, Some(_)) => {
                regions.extend(open.take());
                profiles.push(std::mem::take(&mut profile));
            }
            (CallKind::ProbeEnd, None) => return Err("probe end without begin in the trace".into()),
            (_, Some(region)) => region.entry(short_name(name)).or_insert((*kind, 0)).1 += 1,
            (_, None) => {}
        }
    }
    if regions.len() != names.len() || regions.is_empty() {
        return Err(format!(
            "{image}: {} PROBE lines but {} traced regions",
            names.len(),
            regions.len()
        ));
    }
    let mut figures = Figures::new();
    for (name, region) in names.iter().zip(&regions) {
        let mut libm = 0;
        let mut soft = 0;
        let mut detail = Vec::new();
        for (func, (kind, n)) in region {
            match kind {
                CallKind::Libm => libm += n,
                CallKind::SoftDouble => soft += n,
                _ => {}
            }
            detail.push(format!("{func} x{n}"));
        }
        println!(
            "  [trace] {name}: {libm} libm calls, {soft} soft-double calls: {}",
            detail.join(", ")
        );
        figures.insert(format!("{name}_libm_calls"), libm);
        figures.insert(format!("{name}_soft_double_calls"), soft);
    }
    for (name, profile) in names.iter().zip(&profiles) {
        let total: u64 = profile.values().sum();
        let mut by_cost: Vec<(&String, &u64)> = profile.iter().collect();
        by_cost.sort_by(|a, b| b.1.cmp(a.1));
        println!(
            "  [profile] {name}: {total} instructions traced (the markers' calls included); largest:"
        );
        for (func, n) in by_cost.iter().take(8) {
            println!("  [profile]   {n:>8}  {}", readable(func));
        }
    }
    Ok(figures)
}

/// The guest PC of a `-d exec` line: `Trace 0: 0x... [cs_base/pc/flags/cflags] symbol`.
pub(super) fn trace_pc(line: &str) -> Option<u32> {
    let inside = line.split_once('[')?.1.split_once(']')?.0;
    let pc = inside.split('/').nth(1)?;
    u32::from_str_radix(pc, 16).ok()
}

/// Undoes the `$LT$`-style escapes of legacy mangling, for display.
pub(super) fn readable(name: &str) -> String {
    name.replace("$LT$", "<")
        .replace("$GT$", ">")
        .replace("$C$", ",")
        .replace("$u20$", " ")
        .replace("$RF$", "&")
        .replace("$u27$", "'")
        .replace("..", "::")
}

/// `_ZN4libm4math4cosf4cosf17h...E` -> `libm::math::cosf::cosf`; other names unchanged.
pub(super) fn short_name(mangled: &str) -> String {
    let Some(mut rest) = mangled.strip_prefix("_ZN") else {
        return mangled.to_string();
    };
    let mut parts = Vec::new();
    while let Some(first) = rest.chars().next() {
        if !first.is_ascii_digit() {
            break;
        }
        let digits = rest.chars().take_while(char::is_ascii_digit).count();
        let Ok(len) = rest[..digits].parse::<usize>() else {
            break;
        };
        let Some(part) = rest.get(digits..digits + len) else {
            break;
        };
        rest = &rest[digits + len..];
        // Drop the trailing hash segment `h0123456789abcdef`.
        if !(part.len() == 17 && part.starts_with('h')) {
            parts.push(part);
        }
    }
    if parts.is_empty() {
        mangled.to_string()
    } else {
        parts.join("::")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn trace_lines_and_names() {
        let line = "Trace 0: 0x7efb [00800400/000045c4/00000010/ff020200] kestrel_probe_end";
        assert_eq!(trace_pc(line), Some(0x45c4));
        assert_eq!(trace_pc("garbage"), None);
        assert_eq!(
            short_name("_ZN4libm4math4cosf4cosf17h60444aaca35a26c0E"),
            "libm::math::cosf::cosf"
        );
        assert_eq!(
            call_kind("_ZN4libm4math4cosf4cosf17h60444aaca35a26c0E"),
            Some(CallKind::Libm)
        );
        assert_eq!(call_kind("__aeabi_dmul"), Some(CallKind::SoftDouble));
        assert_eq!(call_kind("__aeabi_memcpy"), None);
    }
}

//! The no-panic check of the linked firmware images: no call path from controller code
//! to the panic handler.
//!
//! The images link the panic machinery whatever the controller does (the semihosting
//! console's `RefCell` and the measurement harness reach `core::panicking::panic_fmt`),
//! so the check is a reachability check over the call graph, not a symbol search:
//!
//! 1. `arm-none-eabi-objdump -d` gives every direct branch (`bl`, `b.w`, conditional
//!    branches, `cbz`) with its target function: the edges of the call graph.
//! 2. The *panicking* functions are the panic roots (`rust_begin_unwind`, the panic
//!    handler, and everything in `core::panicking`) and every function with a direct path
//!    to one of them.
//! 3. Each branch into a panicking function is attributed to source code by the inline
//!    chain of its address (`arm-none-eabi-addr2line -i`, from the images' debug info).
//!    A branch whose chain holds a frame of the controller crates (`src/`, `crates/core`,
//!    `crates/plant`, `crates/qp`, `crates/mpc`, `crates/asmc`, `crates/ffi`) is a path
//!    from controller code to the panic handler. Branches into a panicking function that
//!    is itself controller code are not listed (the sites inside that function are).
//!
//! The check fails on any such site that [`WAIVERS`] does not list, and on a waiver that
//! no image needs any more.
//!
//! Indirect calls (`blx rN`: trait objects, function pointers) have no target in the
//! listing, so they are bounded instead of followed: an indirect call whose inline chain
//! holds controller code must be inside a formatting impl (`<X as core::fmt::Debug>::fmt`,
//! `Display`, where `core::fmt` calls the formatter's `dyn Write`) or listed in
//! [`INDIRECT_WAIVERS`]; and no controller function other than a formatting impl may call
//! into `core::fmt` directly, so the control path never reaches the formatting code. Functions are identified by their
//! demangled name, so the instances of one generic function are one node (which can only
//! add paths). Without the two tools the check is skipped with a message, or fails when
//! `KESTREL_REQUIRE_QEMU=1` (as in CI).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{Result, project_root};

const OBJDUMP: &str = "arm-none-eabi-objdump";
const ADDR2LINE: &str = "arm-none-eabi-addr2line";

/// Source folders of the controller code, relative to the project root.
const CONTROLLER_SOURCES: &[&str] = &[
    "src/",
    "crates/core/src/",
    "crates/plant/src/",
    "crates/qp/src/",
    "crates/mpc/src/",
    "crates/asmc/src/",
    "crates/ffi/src/",
];

/// A controller call site into a panicking function that is accepted, with the reason.
pub(super) struct Waiver {
    /// The innermost controller function of the site's inline chain (demangled, as
    /// addr2line prints it).
    function: &'static str,
    /// The panicking function called.
    callee: &'static str,
    why: &'static str,
}

/// The accepted controller panic sites. Each one is printed by every run of the check.
pub(super) const WAIVERS: &[Waiver] = &[];

/// A controller function whose indirect calls are accepted, with the reason.
pub(super) struct IndirectWaiver {
    /// The image whose call it is: a waiver is required to be used only when that image
    /// is among the images checked (the C image is checked on its own).
    image: &'static str,
    /// The start of the innermost controller function's demangled name.
    function: &'static str,
    why: &'static str,
}

/// Indirect calls in controller code outside the formatting impls, accepted. Each is
/// printed by every run of the check.
pub(super) const INDIRECT_WAIVERS: &[IndirectWaiver] = &[IndirectWaiver {
    image: "budget",
    function: "kestrel_mpc::reference::ReferencePreview<T,_>::from_fn",
    why: "calls the sampling function its caller passes; inlined into the budget image's \
          set-up, which passes a function pointer (its stress table). The cascade's own \
          uses pass closures, called directly",
}];

/// One branch from controller code into a panicking function.
#[derive(Clone, PartialEq, Eq, PartialOrd, Ord)]
pub(super) struct Site {
    /// The inline chain, innermost first: `function (file:line)`.
    chain: Vec<String>,
    /// The innermost controller function of the chain.
    function: String,
    callee: String,
    address: u64,
}

/// The result of the check on one image.
pub(super) struct Report {
    pub(super) sites: Vec<Site>,
    pub(super) indirect_calls: Vec<Indirect>,
    /// Direct calls into `core::fmt` from controller functions that are not formatting
    /// impls.
    pub(super) formatting_calls: Vec<Indirect>,
}

/// Whether a function is a formatting impl (`<X as core::fmt::Debug>::fmt`, `Display`).
fn is_formatting(function: &str) -> bool {
    function.contains(" as core::fmt::") && function.ends_with(">::fmt")
}

/// An indirect call (`blx rN`, a call through a function pointer or a trait object) whose
/// inline chain holds controller code.
#[derive(Clone, PartialEq, Eq, PartialOrd, Ord)]
pub(super) struct Indirect {
    /// The innermost controller function of the chain.
    function: String,
    /// Its controller source location.
    location: String,
    address: u64,
}

pub(super) fn tools_available() -> bool {
    [OBJDUMP, ADDR2LINE].iter().all(|tool| {
        Command::new(tool)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

fn tool_output(mut c: Command) -> Result<String> {
    let out = c.output().map_err(|e| format!("cannot start {c:?}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{c:?} failed with {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// A direct branch of the disassembly: `(site, caller, callee)`.
pub(super) struct Branch {
    site: u64,
    caller: String,
    callee: String,
}

/// The functions of an `objdump -d -C --no-show-raw-insn` listing (name → start) and its
/// branches to other functions; `indirect` counts the `blx rN` / `bx rN` calls per
/// function (`bx lr` returns are not counted).
pub(super) struct Disassembly {
    functions: BTreeMap<String, u64>,
    branches: Vec<Branch>,
    indirect: Vec<(u64, String)>,
}

/// The symbol of a branch operand `ADDR <name>` or `ADDR <name+0x1c>`: `(name, offset)`.
fn branch_target(operands: &str) -> Option<(&str, bool)> {
    let open = operands.find('<')?;
    let close = operands.rfind('>')?;
    let inner = operands.get(open + 1..close)?;
    // A `+0x…` suffix is an offset inside the named symbol (C++-style names hold no `+`).
    match inner.rsplit_once("+0x") {
        Some((name, off)) if off.chars().all(|c| c.is_ascii_hexdigit()) => Some((name, true)),
        _ => Some((inner, false)),
    }
}

pub(super) fn parse_disassembly(listing: &str) -> Disassembly {
    let mut functions = BTreeMap::new();
    let mut branches = Vec::new();
    let mut indirect = Vec::new();
    let mut current = String::new();
    for line in listing.lines() {
        // `0000abcd <name>:` starts a function.
        if let Some(head) = line.strip_suffix(">:")
            && let Some((addr, name)) = head.split_once(" <")
            && let Ok(addr) = u64::from_str_radix(addr, 16)
        {
            current = name.to_string();
            functions.entry(current.clone()).or_insert(addr);
            continue;
        }
        // `    eb4:\tbl\tc1d8 <core::panicking::panic_bounds_check>`
        let mut fields = line.trim_start().splitn(3, '\t');
        let (Some(addr), Some(mnemonic)) = (fields.next(), fields.next()) else {
            continue;
        };
        let Some(Ok(site)) = addr.strip_suffix(':').map(|a| u64::from_str_radix(a, 16)) else {
            continue;
        };
        let operands = fields.next().unwrap_or("").trim();
        let is_branch = mnemonic.starts_with('b') || mnemonic.starts_with("cb");
        if !is_branch || mnemonic.starts_with("bic") || mnemonic.starts_with("bfi") {
            continue;
        }
        if (mnemonic.starts_with("blx") || mnemonic.starts_with("bx")) && !operands.contains('<') {
            if operands != "lr" {
                indirect.push((site, current.clone()));
            }
            continue;
        }
        if let Some((name, _)) = branch_target(operands)
            && name != current
        {
            branches.push(Branch {
                site,
                caller: current.clone(),
                callee: name.to_string(),
            });
        }
    }
    Disassembly {
        functions,
        branches,
        indirect,
    }
}

/// The panic roots: the panic handler and `core::panicking`.
fn is_panic_root(name: &str) -> bool {
    name.contains("rust_begin_unwind")
        || name.starts_with("core::panicking::")
        || name.contains("panic_handler")
}

/// Every function with a direct path to a panic root (the roots included).
pub(super) fn panicking(d: &Disassembly) -> BTreeSet<String> {
    let mut callers: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for b in &d.branches {
        callers.entry(&b.callee).or_default().push(&b.caller);
    }
    let mut set: BTreeSet<String> = d
        .functions
        .keys()
        .filter(|f| is_panic_root(f))
        .cloned()
        .collect();
    let mut work: Vec<String> = set.iter().cloned().collect();
    while let Some(f) = work.pop() {
        for caller in callers.get(f.as_str()).into_iter().flatten() {
            if set.insert((*caller).to_string()) {
                work.push((*caller).to_string());
            }
        }
    }
    set
}

/// The inline chains of `addresses` (innermost frame first), each frame `(function,
/// file:line)`.
fn inline_chains(elf: &Path, addresses: &[u64]) -> Result<Vec<Vec<(String, String)>>> {
    if addresses.is_empty() {
        return Ok(Vec::new());
    }
    let mut c = Command::new(ADDR2LINE);
    c.args(["-a", "-i", "-f", "-C", "-e"]).arg(elf);
    for a in addresses {
        c.arg(format!("{a:#x}"));
    }
    let text = tool_output(c)?;
    let mut chains: Vec<Vec<(String, String)>> = Vec::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if line.starts_with("0x") {
            chains.push(Vec::new());
            continue;
        }
        let location = lines.next().unwrap_or("??:?").to_string();
        if let Some(chain) = chains.last_mut() {
            chain.push((line.to_string(), location));
        }
    }
    if chains.len() != addresses.len() {
        return Err(format!(
            "{ADDR2LINE} returned {} chains for {} addresses",
            chains.len(),
            addresses.len()
        ));
    }
    Ok(chains)
}

fn controller_file(root: &Path, location: &str) -> Option<String> {
    let file = location.rsplit_once(':').map_or(location, |(f, _)| f);
    let relative = Path::new(file).strip_prefix(root).ok()?;
    let relative = relative.to_string_lossy().replace('\\', "/");
    CONTROLLER_SOURCES
        .iter()
        .any(|dir| relative.starts_with(dir))
        .then(|| location.replacen(&format!("{}/", root.display()), "", 1))
}

/// A location outside the project without its machine-specific prefix: `library/…` for
/// the standard library, `CRATE-VERSION/…` for a registry crate.
fn short_location(location: &str) -> String {
    if let Some(at) = location.find("/library/")
        && location.starts_with("/rustc/")
    {
        return location[at + 1..].to_string();
    }
    if let Some((_, tail)) = location.split_once("/registry/src/")
        && let Some((_, path)) = tail.split_once('/')
    {
        return path.to_string();
    }
    location.to_string()
}

/// Runs the check's analysis on one ELF file.
pub(super) fn analyse(elf: &Path) -> Result<Report> {
    let root = project_root();
    let mut c = Command::new(OBJDUMP);
    c.args(["-d", "-C", "--no-show-raw-insn"]).arg(elf);
    let d = parse_disassembly(&tool_output(c)?);
    let panicking = panicking(&d);

    // Whether a function is controller code: the outermost frame of its first address.
    let candidates: Vec<&Branch> = d
        .branches
        .iter()
        .filter(|b| panicking.contains(&b.callee))
        .collect();
    let callees: Vec<&String> = candidates
        .iter()
        .map(|b| &b.callee)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let callee_starts: Vec<u64> = callees
        .iter()
        .map(|f| d.functions.get(*f).copied().unwrap_or(0))
        .collect();
    let callee_is_controller: BTreeMap<&String, bool> = callees
        .iter()
        .copied()
        .zip(inline_chains(elf, &callee_starts)?.iter().map(|chain| {
            chain
                .last()
                .is_some_and(|(_, loc)| controller_file(&root, loc).is_some())
        }))
        .collect();

    let sites_at: Vec<u64> = candidates.iter().map(|b| b.site).collect();
    let mut sites = Vec::new();
    for (b, chain) in candidates.iter().zip(inline_chains(elf, &sites_at)?) {
        if callee_is_controller
            .get(&b.callee)
            .copied()
            .unwrap_or(false)
        {
            continue;
        }
        let innermost = chain
            .iter()
            .find(|(_, loc)| controller_file(&root, loc).is_some());
        let Some((function, _)) = innermost else {
            continue;
        };
        sites.push(Site {
            chain: chain
                .iter()
                .map(|(f, loc)| {
                    let loc = controller_file(&root, loc).unwrap_or_else(|| short_location(loc));
                    format!("{f} ({loc})")
                })
                .collect(),
            function: function.clone(),
            callee: b.callee.clone(),
            address: b.site,
        });
    }
    sites.sort();

    let indirect_at: Vec<u64> = d.indirect.iter().map(|(a, _)| *a).collect();
    // Direct calls into `core::fmt` from controller code that is not itself a formatting
    // impl: the control path must not format (formatting is where the indirect calls are).
    let fmt_calls: Vec<&Branch> = d
        .branches
        .iter()
        .filter(|b| b.callee.starts_with("core::fmt::") && !is_formatting(&b.caller))
        .collect();
    let fmt_at: Vec<u64> = fmt_calls.iter().map(|b| b.site).collect();
    let mut formatting_calls = Vec::new();
    for (b, chain) in fmt_calls.iter().zip(inline_chains(elf, &fmt_at)?) {
        let innermost = chain
            .iter()
            .find(|(_, loc)| controller_file(&root, loc).is_some());
        if let Some((function, loc)) = innermost
            && !is_formatting(function)
        {
            formatting_calls.push(Indirect {
                function: format!("{function} -> {}", b.callee),
                location: controller_file(&root, loc).unwrap_or_else(|| short_location(loc)),
                address: b.site,
            });
        }
    }
    let mut indirect_calls = Vec::new();
    for ((address, _), chain) in d.indirect.iter().zip(inline_chains(elf, &indirect_at)?) {
        let innermost = chain
            .iter()
            .find(|(_, loc)| controller_file(&root, loc).is_some());
        if let Some((function, loc)) = innermost {
            indirect_calls.push(Indirect {
                function: function.clone(),
                location: controller_file(&root, loc).unwrap_or_else(|| short_location(loc)),
                address: *address,
            });
        }
    }
    Ok(Report {
        sites,
        indirect_calls,
        formatting_calls,
    })
}

fn waiver_for(site: &Site) -> Option<usize> {
    WAIVERS
        .iter()
        .position(|w| w.function == site.function && w.callee == site.callee)
}

/// Checks every image (`(name, ELF)`); prints each controller panic site and the waivers,
/// and fails on an unwaived site or a waiver no image needs.
pub(super) fn check(images: &[(String, PathBuf)]) -> Result<()> {
    if !tools_available() {
        let message =
            format!("no-panic check: {OBJDUMP} and {ADDR2LINE} not found (binutils-arm-none-eabi)");
        if std::env::var("KESTREL_REQUIRE_QEMU").is_ok_and(|v| v == "1") {
            return Err(format!(
                "{message}; it cannot be skipped (KESTREL_REQUIRE_QEMU=1)"
            ));
        }
        eprintln!("{message}: SKIPPED");
        return Ok(());
    }
    let mut used = vec![false; WAIVERS.len()];
    let mut indirect_used = vec![false; INDIRECT_WAIVERS.len()];
    let mut failures = String::new();
    println!("\nno-panic check (paths from controller code to the panic handler):");
    for (name, elf) in images {
        let report = analyse(elf)?;
        let mut unwaived = 0usize;
        for site in &report.sites {
            let waiver = waiver_for(site);
            if let Some(i) = waiver {
                used[i] = true;
            } else {
                unwaived += 1;
                let _ = writeln!(
                    failures,
                    "  [{name}] {:#x}: {} -> {}\n      {}",
                    site.address,
                    site.function,
                    site.callee,
                    site.chain.join("\n      ")
                );
            }
        }
        let mut formatting = 0usize;
        for i in &report.indirect_calls {
            if is_formatting(&i.function) {
                formatting += 1;
            } else if let Some(k) = INDIRECT_WAIVERS
                .iter()
                .position(|w| w.image == name && i.function.starts_with(w.function))
            {
                indirect_used[k] = true;
            } else {
                let _ = writeln!(
                    failures,
                    "  [{name}] {:#x}: indirect call in {} ({}), not a formatting impl",
                    i.address, i.function, i.location
                );
            }
        }
        for i in &report.formatting_calls {
            let _ = writeln!(
                failures,
                "  [{name}] {:#x}: controller code formats: {} ({})",
                i.address, i.function, i.location
            );
        }
        println!(
            "  {name:<12} {:>3} controller panic sites ({unwaived} not waived), {} indirect \
             calls in controller code ({formatting} in formatting impls), {} calls into \
             core::fmt outside them",
            report.sites.len(),
            report.indirect_calls.len(),
            report.formatting_calls.len()
        );
    }
    println!("  indirect-call waivers:");
    for (w, used) in INDIRECT_WAIVERS.iter().zip(&indirect_used) {
        if !images.iter().any(|(name, _)| name == w.image) {
            continue;
        }
        let state = if *used { "needed" } else { "UNUSED" };
        println!("    {state:<7} [{}] {}: {}", w.image, w.function, w.why);
        if !used {
            let _ = writeln!(
                failures,
                "  indirect-call waiver no image needs any more (remove it): {}",
                w.function
            );
        }
    }
    if !WAIVERS.is_empty() {
        println!("  waivers:");
        for (w, used) in WAIVERS.iter().zip(&used) {
            let state = if *used { "needed" } else { "UNUSED" };
            println!("    {state:<7} {} -> {}: {}", w.function, w.callee, w.why);
        }
    }
    for (w, used) in WAIVERS.iter().zip(&used) {
        if !used {
            let _ = writeln!(
                failures,
                "  waiver no image needs any more (remove it): {} -> {}",
                w.function, w.callee
            );
        }
    }
    if failures.is_empty() {
        println!("  no unwaived path from controller code to the panic handler");
        Ok(())
    } else {
        Err(format!(
            "no-panic check failed: controller code reaches the panic handler\n{failures}"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LISTING: &str = "\
00000100 <kestrel::step>:
     100:\tpush\t{r7, lr}
     102:\tbcs.w\t120 <kestrel::step+0x20>
     106:\tbl\t200 <core::panicking::panic_bounds_check>
     10a:\tbl\t300 <helper>
     10e:\tblx\tr3
     110:\tbx\tlr
00000200 <core::panicking::panic_bounds_check>:
     200:\tbl\t400 <core::panicking::panic_fmt>
00000300 <helper>:
     300:\tb.w\t500 <leaf>
00000400 <core::panicking::panic_fmt>:
     400:\tbl\t600 <__rustc::rust_begin_unwind>
00000500 <leaf>:
     500:\tbx\tlr
00000600 <__rustc::rust_begin_unwind>:
     600:\tb.n\t600 <__rustc::rust_begin_unwind>
";

    #[test]
    fn formatting_impls_are_told_from_other_functions() {
        assert!(is_formatting(
            "<kestrel_asmc::error::AsmcError as core::fmt::Debug>::fmt"
        ));
        assert!(is_formatting(
            "<kestrel::input::InputFault as core::fmt::Display>::fmt"
        ));
        assert!(!is_formatting("kestrel::FlightController<T,_>::step"));
        assert!(!is_formatting("core::fmt::write"));
        assert!(!is_formatting(
            "<kestrel::Faults as core::fmt::Debug>::fmt::helper"
        ));
    }

    #[test]
    fn branches_and_panicking_functions_are_found() {
        let d = parse_disassembly(LISTING);
        assert_eq!(d.functions.len(), 6);
        let edges: Vec<(u64, &str, &str)> = d
            .branches
            .iter()
            .map(|b| (b.site, b.caller.as_str(), b.callee.as_str()))
            .collect();
        assert_eq!(
            edges,
            [
                (
                    0x106,
                    "kestrel::step",
                    "core::panicking::panic_bounds_check"
                ),
                (0x10a, "kestrel::step", "helper"),
                (
                    0x200,
                    "core::panicking::panic_bounds_check",
                    "core::panicking::panic_fmt"
                ),
                (0x300, "helper", "leaf"),
                (
                    0x400,
                    "core::panicking::panic_fmt",
                    "__rustc::rust_begin_unwind"
                ),
            ]
        );
        assert_eq!(d.indirect, [(0x10e, "kestrel::step".to_string())]);
        let p = panicking(&d);
        assert!(p.contains("kestrel::step"));
        assert!(p.contains("core::panicking::panic_bounds_check"));
        assert!(!p.contains("helper"));
        assert!(!p.contains("leaf"));
    }

    #[test]
    fn controller_files_are_recognised() {
        let root = Path::new("/repo");
        assert_eq!(
            controller_file(root, "/repo/crates/qp/src/fallback.rs:255").as_deref(),
            Some("crates/qp/src/fallback.rs:255")
        );
        assert!(controller_file(root, "/repo/firmware/src/bin/golden.rs:3").is_none());
        assert!(controller_file(root, "/repo/crates/sim/src/lib.rs:3").is_none());
        assert!(controller_file(root, "??:?").is_none());
        assert_eq!(
            short_location("/rustc/0123abcd/library/core/src/array/mod.rs:935"),
            "library/core/src/array/mod.rs:935"
        );
        assert_eq!(
            short_location(
                "/home/u/.cargo/registry/src/index.crates.io-1949/nalgebra-0.35.0/src/base/ops.rs:46"
            ),
            "nalgebra-0.35.0/src/base/ops.rs:46"
        );
    }
}

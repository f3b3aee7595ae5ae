//! A minimal reader for the little-endian ELF32 files the linker writes: section sizes
//! (flash and RAM figures) and function symbols (for the call trace).

use super::{Figures, Result};

pub(super) const SHF_WRITE: u32 = 0x1;
pub(super) const SHF_ALLOC: u32 = 0x2;
pub(super) const SHF_EXECINSTR: u32 = 0x4;
pub(super) const SHT_SYMTAB: u32 = 2;
pub(super) const SHT_NOBITS: u32 = 8;
pub(super) const STT_FUNC: u8 = 2;

pub(super) struct Section {
    kind: u32,
    flags: u32,
    offset: u32,
    size: u32,
    link: u32,
}

pub(super) struct Symbol {
    pub(super) name: String,
    pub(super) value: u32,
    pub(super) size: u32,
}

pub(super) fn read_u16(data: &[u8], at: usize) -> Result<u16> {
    data.get(at..at + 2)
        .and_then(|b| b.try_into().ok())
        .map(u16::from_le_bytes)
        .ok_or_else(|| format!("ELF truncated at offset {at}"))
}

pub(super) fn read_u32(data: &[u8], at: usize) -> Result<u32> {
    data.get(at..at + 4)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)
        .ok_or_else(|| format!("ELF truncated at offset {at}"))
}

pub(super) fn sections(elf: &[u8]) -> Result<Vec<Section>> {
    if elf.get(..6) != Some(&[0x7f, b'E', b'L', b'F', 1, 1]) {
        return Err("not a little-endian ELF32 file".into());
    }
    let shoff = read_u32(elf, 0x20)? as usize;
    let shentsize = usize::from(read_u16(elf, 0x2e)?);
    let shnum = usize::from(read_u16(elf, 0x30)?);
    if shentsize < 40 {
        return Err(format!("unexpected ELF section header size {shentsize}"));
    }
    (0..shnum)
        .map(|i| {
            let h = shoff + i * shentsize;
            Ok(Section {
                kind: read_u32(elf, h + 4)?,
                flags: read_u32(elf, h + 8)?,
                offset: read_u32(elf, h + 16)?,
                size: read_u32(elf, h + 20)?,
                link: read_u32(elf, h + 24)?,
            })
        })
        .collect()
}

pub(super) fn c_string(data: &[u8], at: usize) -> Result<String> {
    let tail = data
        .get(at..)
        .ok_or_else(|| format!("ELF string offset {at} out of range"))?;
    let end = tail.iter().position(|&b| b == 0).unwrap_or(tail.len());
    Ok(String::from_utf8_lossy(&tail[..end]).into_owned())
}

/// `text_bytes` (executable), `rodata_bytes` (read-only data, vector table included),
/// `data_bytes` (initialised RAM, its image also in flash), `bss_bytes` (zeroed and
/// uninitialised RAM) and `flash_bytes` = text + rodata + data.
pub(super) fn elf_sizes(elf: &[u8]) -> Result<Figures> {
    let (mut text, mut rodata, mut data, mut bss) = (0u64, 0u64, 0u64, 0u64);
    for s in sections(elf)? {
        if s.flags & SHF_ALLOC == 0 {
            continue;
        }
        let size = u64::from(s.size);
        if s.kind == SHT_NOBITS {
            bss += size;
        } else if s.flags & SHF_WRITE != 0 {
            data += size;
        } else if s.flags & SHF_EXECINSTR != 0 {
            text += size;
        } else {
            rodata += size;
        }
    }
    Ok(Figures::from([
        ("text_bytes".to_string(), text),
        ("rodata_bytes".to_string(), rodata),
        ("data_bytes".to_string(), data),
        ("bss_bytes".to_string(), bss),
        ("flash_bytes".to_string(), text + rodata + data),
    ]))
}

pub(super) fn elf_functions(elf: &[u8]) -> Result<Vec<Symbol>> {
    let all = sections(elf)?;
    let symtab = all
        .iter()
        .find(|s| s.kind == SHT_SYMTAB)
        .ok_or("ELF has no symbol table")?;
    let strtab = all
        .get(symtab.link as usize)
        .ok_or("ELF symbol table has no string table")?;
    let mut out = Vec::new();
    let count = symtab.size as usize / 16;
    for i in 0..count {
        let at = symtab.offset as usize + i * 16;
        let info = *elf.get(at + 12).ok_or("ELF symbol table truncated")?;
        if info & 0xf != STT_FUNC {
            continue;
        }
        let name = c_string(elf, strtab.offset as usize + read_u32(elf, at)? as usize)?;
        out.push(Symbol {
            name,
            value: read_u32(elf, at + 4)?,
            size: read_u32(elf, at + 8)?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    /// A little-endian ELF32 with a null section, `.text` (alloc+exec, 100 B), `.rodata`
    /// (alloc, 20 B), `.data` (alloc+write, 8 B), `.bss` (alloc+write, NOBITS, 64 B) and a
    /// non-allocated `.comment` (5 B).
    fn synthetic_elf() -> Vec<u8> {
        let sections: [(u32, u32, u32); 6] = [
            (0, 0, 0),
            (1, SHF_ALLOC | SHF_EXECINSTR, 100),
            (1, SHF_ALLOC, 20),
            (1, SHF_ALLOC | SHF_WRITE, 8),
            (SHT_NOBITS, SHF_ALLOC | SHF_WRITE, 64),
            (1, 0, 5),
        ];
        let mut elf = vec![0u8; 52];
        elf[..6].copy_from_slice(&[0x7f, b'E', b'L', b'F', 1, 1]);
        elf[0x20..0x24].copy_from_slice(&52u32.to_le_bytes());
        elf[0x2e..0x30].copy_from_slice(&40u16.to_le_bytes());
        elf[0x30..0x32].copy_from_slice(&(sections.len() as u16).to_le_bytes());
        for (kind, flags, size) in sections {
            let mut h = [0u8; 40];
            h[4..8].copy_from_slice(&kind.to_le_bytes());
            h[8..12].copy_from_slice(&flags.to_le_bytes());
            h[20..24].copy_from_slice(&size.to_le_bytes());
            elf.extend_from_slice(&h);
        }
        elf
    }
    #[test]
    fn elf_sections_are_classified() {
        let sizes = elf_sizes(&synthetic_elf()).unwrap();
        assert_eq!(sizes["text_bytes"], 100);
        assert_eq!(sizes["rodata_bytes"], 20);
        assert_eq!(sizes["data_bytes"], 8);
        assert_eq!(sizes["bss_bytes"], 64);
        assert_eq!(sizes["flash_bytes"], 128);
        assert!(elf_sizes(b"\x7fELF\x02\x01").is_err());
        assert!(elf_sizes(&synthetic_elf()[..60]).is_err());
        assert!(elf_functions(&synthetic_elf()).is_err()); // no symbol table
    }
}

//! A crate's files, their module tree and the arrows between files: file A points at file B
//! when A's code (not its `#[cfg(test)]` items) names a path that resolves into B, through
//! `crate::`, `super::`, `self::`, a child module or an import, and through re-exports to the
//! file that defines the name.

use crate::lex::tokens;
use crate::scan::{Scan, Use, scan};
use std::collections::{BTreeMap, BTreeSet};

/// One crate: its files by path (relative to its `src/`), and which file each module is in.
#[derive(Debug)]
pub struct Crate {
    files: BTreeMap<String, Scan>,
    modules: BTreeMap<Vec<String>, String>,
}

/// `from` uses `names` of `to`.
pub type Arrows = BTreeMap<(String, String), BTreeSet<String>>;

impl Crate {
    /// The crate whose root file is `root`, with `read` giving a file's text by its path.
    pub fn load(root: &str, read: &dyn Fn(&str) -> Option<String>) -> Crate {
        let mut krate = Crate { files: BTreeMap::new(), modules: BTreeMap::new() };
        let mut todo = vec![(Vec::new(), root.to_string(), true)];
        while let Some((module, file, is_root)) = todo.pop() {
            let Some(text) = read(&file) else { continue };
            let Some(scan) = scan(&tokens(&text)) else { continue };
            let dir = match file.rfind('/') {
                Some(slash) => &file[..=slash],
                None => "",
            };
            let stem = file.trim_end_matches(".rs");
            let base = if is_root || file.ends_with("mod.rs") { dir.to_string() } else { format!("{stem}/") };
            for inner in &scan.inline {
                let mut path = module.clone();
                path.extend(inner.iter().cloned());
                krate.modules.insert(path, file.clone());
            }
            for (scope, name, path_attr) in &scan.mods {
                let mut child = module.clone();
                child.extend(scope.iter().cloned());
                child.push(name.clone());
                let found = match path_attr {
                    Some(p) => Some(normalise(&format!("{dir}{p}"))),
                    None => {
                        let nested: String = scope.iter().map(|s| format!("{s}/")).collect();
                        [format!("{base}{nested}{name}.rs"), format!("{base}{nested}{name}/mod.rs")]
                            .into_iter()
                            .find(|f| read(f).is_some())
                    }
                };
                if let Some(f) = found {
                    todo.push((child, f, false));
                }
            }
            krate.modules.insert(module, file.clone());
            krate.files.insert(file, scan);
        }
        krate
    }

    /// The arrows between different files of the crate, but none into the root: `crate::Name`
    /// of an item the root itself defines is the crate's, not a file's.
    pub fn arrows(&self) -> Arrows {
        let root = &self.modules[&Vec::new()];
        let mut arrows = Arrows::new();
        for (module, file) in &self.modules {
            let Some(scan) = self.files.get(file) else { continue };
            let scope = self.scope_of(module, file);
            let uses = scan.uses.iter().filter(|u| u.scope == scope).map(|u| u.path.clone());
            let paths = scan.paths.iter().filter(|(s, _)| *s == scope).map(|(_, p)| p.clone());
            for path in uses.chain(paths) {
                if let Some((target, rest)) = self.resolve(module, &path, 0) {
                    let to = &self.modules[&target];
                    if to != file && to != root {
                        let name = rest.first().or(target.last()).cloned().unwrap_or_else(|| "crate".into());
                        arrows.entry((file.clone(), to.clone())).or_default().insert(name);
                    }
                }
            }
        }
        arrows
    }

    /// The inline-module scope of `module` inside `file` (empty for the file's own module).
    fn scope_of(&self, module: &[String], file: &str) -> Vec<String> {
        let top = self
            .modules
            .iter()
            .filter(|(m, f)| *f == file && module.starts_with(m))
            .map(|(m, _)| m.len())
            .min()
            .unwrap_or(module.len());
        module[top..].to_vec()
    }

    /// The imports written in `module`.
    fn imports_of<'a>(&'a self, module: &'a [String]) -> impl Iterator<Item = &'a Use> + 'a {
        let file = self.modules.get(module);
        let scope = file.map(|f| self.scope_of(module, f)).unwrap_or_default();
        file.and_then(|f| self.files.get(f))
            .into_iter()
            .flat_map(|scan| scan.uses.iter())
            .filter(move |u| u.scope == scope)
    }

    /// The module `path` names from `module` and the segments after it, or `None` if it names
    /// nothing of this crate.
    fn resolve(&self, module: &[String], path: &[String], depth: usize) -> Option<(Vec<String>, Vec<String>)> {
        if depth > 16 {
            return None;
        }
        let mut cur: Vec<String>;
        let mut i = 1;
        match path.first()?.as_str() {
            "crate" => cur = Vec::new(),
            "self" => cur = module.to_vec(),
            "super" => {
                cur = module.to_vec();
                cur.pop()?;
                while path.get(i).is_some_and(|s| s == "super") {
                    cur.pop()?;
                    i += 1;
                }
            }
            first => {
                let mut child = module.to_vec();
                child.push(first.to_string());
                if self.modules.contains_key(&child) {
                    cur = child;
                } else {
                    return self.through_import(module, path, depth);
                }
            }
        }
        while let Some(seg) = path.get(i) {
            let mut next = cur.clone();
            next.push(seg.clone());
            if !self.modules.contains_key(&next) {
                break;
            }
            cur = next;
            i += 1;
        }
        let rest = path[i..].to_vec();
        if !rest.is_empty()
            && let Some(found) = self.through_import(&cur, &rest, depth)
        {
            return Some(found);
        }
        Some((cur, rest))
    }

    /// `path` whose first segment is a name an import of `module` binds, resolved through it.
    fn through_import(&self, module: &[String], path: &[String], depth: usize) -> Option<(Vec<String>, Vec<String>)> {
        let import = self.imports_of(module).find(|u| u.name.as_deref() == Some(path[0].as_str()))?;
        let mut full = import.path.clone();
        full.extend(path[1..].iter().cloned());
        self.resolve(module, &full, depth + 1)
    }
}

/// `a/b/../c.rs` as `a/c.rs`.
fn normalise(path: &str) -> String {
    let mut out: Vec<&str> = Vec::new();
    for part in path.split('/') {
        match part {
            ".." => {
                out.pop();
            }
            "." | "" => {}
            p => out.push(p),
        }
    }
    out.join("/")
}

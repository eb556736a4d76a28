//! One file's module declarations, `use` imports and paths, outside `#[cfg(test)]` items.

use crate::lex::Token;

/// What a file declares and names, each with the inline module it is written in (`scope`, empty
/// at the file's top level).
#[derive(Debug, Default)]
pub struct Scan {
    /// `mod name;` (a module in a file of its own), with its `#[path]` if any.
    pub mods: Vec<(Vec<String>, String, Option<String>)>,
    /// `mod name { .. }`.
    pub inline: Vec<Vec<String>>,
    pub uses: Vec<Use>,
    /// Paths outside `use` of two segments or more (`a::b`).
    pub paths: Vec<(Vec<String>, Vec<String>)>,
}

/// One leaf of a `use` tree.
#[derive(Debug, Clone)]
pub struct Use {
    pub scope: Vec<String>,
    pub path: Vec<String>,
    /// The name it binds (`None` for a glob or `_`).
    pub name: Option<String>,
}

/// Scans `tokens`, or `None` if the whole file is `#![cfg(test)]`.
pub fn scan(tokens: &[Token]) -> Option<Scan> {
    if starts_test_only(tokens) {
        return None;
    }
    let tokens = without_test_items(tokens);
    let mut scan = Scan::default();
    // Inline modules open: their name and the brace depth inside them.
    let mut open: Vec<(String, usize)> = Vec::new();
    let mut depth = 0;
    let mut path_attr: Option<String> = None;
    let mut i = 0;
    while i < tokens.len() {
        let scope: Vec<String> = open.iter().map(|(name, _)| name.clone()).collect();
        match &tokens[i] {
            Token::Punct('{') => {
                depth += 1;
                i += 1;
            }
            Token::Punct('}') => {
                if open.last().is_some_and(|&(_, d)| d == depth) {
                    open.pop();
                }
                depth -= 1;
                i += 1;
            }
            Token::Punct('#') if is_path_attr(&tokens[i..]) => {
                if let Some(Token::Str(p)) = tokens.get(i + 4) {
                    path_attr = Some(p.clone());
                }
                i += 6;
            }
            Token::Ident(kw) if kw == "mod" => {
                if let Some(Token::Ident(name)) = tokens.get(i + 1) {
                    match tokens.get(i + 2) {
                        Some(Token::Punct(';')) => scan.mods.push((scope, name.clone(), path_attr.take())),
                        Some(Token::Punct('{')) => {
                            let mut inner = scope;
                            inner.push(name.clone());
                            scan.inline.push(inner);
                            depth += 1;
                            open.push((name.clone(), depth));
                            i += 1;
                        }
                        _ => {}
                    }
                }
                i += 2;
            }
            Token::Ident(kw) if kw == "use" => {
                let end = (i..tokens.len()).find(|&j| tokens[j] == Token::Punct(';')).unwrap_or(tokens.len());
                let mut leaves = Vec::new();
                use_tree(&tokens[i + 1..end], &[], &mut leaves);
                scan.uses.extend(leaves.into_iter().map(|(path, name)| Use { scope: scope.clone(), path, name }));
                i = end + 1;
            }
            Token::Ident(first) if tokens.get(i + 1) == Some(&Token::Path) && !after_path(&tokens, i) => {
                let mut path = vec![first.clone()];
                let mut j = i + 1;
                while tokens.get(j) == Some(&Token::Path) {
                    match tokens.get(j + 1) {
                        Some(Token::Ident(seg)) => path.push(seg.clone()),
                        _ => break,
                    }
                    j += 2;
                }
                if path.len() > 1 {
                    scan.paths.push((scope, path));
                }
                i = j;
            }
            _ => i += 1,
        }
    }
    Some(scan)
}

/// Whether the token before `i` is `::` (so `i` continues a path) or `$` (`$crate`, kept: it
/// is read as `crate`).
fn after_path(tokens: &[Token], i: usize) -> bool {
    i > 0 && tokens[i - 1] == Token::Path
}

/// `#![cfg(test)]` as the file's first attribute.
fn starts_test_only(tokens: &[Token]) -> bool {
    let mut i = 0;
    while tokens.get(i) == Some(&Token::Punct('#')) && tokens.get(i + 1) == Some(&Token::Punct('!')) {
        if is_cfg_test(&tokens[i + 2..]) {
            return true;
        }
        i = group_end(tokens, i + 2);
    }
    false
}

/// `#[path = "..."]` at the start of `tokens`.
fn is_path_attr(tokens: &[Token]) -> bool {
    matches!(
        tokens,
        [Token::Punct('#'), Token::Punct('['), Token::Ident(p), Token::Punct('='), Token::Str(_), Token::Punct(']'), ..]
            if p == "path"
    )
}

/// `[cfg(test)]` at the start of `tokens`.
fn is_cfg_test(tokens: &[Token]) -> bool {
    matches!(
        tokens,
        [Token::Punct('['), Token::Ident(cfg), Token::Punct('('), Token::Ident(test), Token::Punct(')'), Token::Punct(']'), ..]
            if cfg == "cfg" && test == "test"
    )
}

/// `tokens` without the items under `#[cfg(test)]` (attribute, later attributes and item).
fn without_test_items(tokens: &[Token]) -> Vec<Token> {
    let mut out = Vec::with_capacity(tokens.len());
    let mut i = 0;
    while i < tokens.len() {
        if tokens[i] == Token::Punct('#') && is_cfg_test(&tokens[i + 1..]) {
            let mut j = group_end(tokens, i + 1);
            while tokens.get(j) == Some(&Token::Punct('#')) && tokens.get(j + 1) == Some(&Token::Punct('[')) {
                j = group_end(tokens, j + 1);
            }
            i = item_end(tokens, j);
        } else {
            out.push(tokens[i].clone());
            i += 1;
        }
    }
    out
}

/// The index after the bracketed group opening at `i`.
fn group_end(tokens: &[Token], i: usize) -> usize {
    let mut depth = 0i32;
    for (j, token) in tokens.iter().enumerate().skip(i) {
        match token {
            Token::Punct('(' | '[' | '{') => depth += 1,
            Token::Punct(')' | ']' | '}') => {
                depth -= 1;
                if depth == 0 {
                    return j + 1;
                }
            }
            _ => {}
        }
    }
    tokens.len()
}

/// The index after the item starting at `i`: its `;` or its body's closing brace.
fn item_end(tokens: &[Token], i: usize) -> usize {
    let mut j = i;
    while j < tokens.len() {
        match tokens[j] {
            Token::Punct(';') => return j + 1,
            Token::Punct('{') => return group_end(tokens, j),
            Token::Punct('(' | '[') => j = group_end(tokens, j),
            _ => j += 1,
        }
    }
    j
}

/// The leaves of the use tree `tokens` under `prefix`: each full path and the name it binds.
fn use_tree(tokens: &[Token], prefix: &[String], out: &mut Vec<(Vec<String>, Option<String>)>) {
    let mut path = prefix.to_vec();
    let mut i = 0;
    while i < tokens.len() {
        match &tokens[i] {
            Token::Ident(seg) if seg == "as" => {
                let name = match tokens.get(i + 1) {
                    Some(Token::Ident(alias)) if alias != "_" => Some(alias.clone()),
                    _ => None,
                };
                out.push((path, name));
                return;
            }
            Token::Ident(seg) => {
                path.push(seg.clone());
                i += 1;
            }
            Token::Path | Token::Punct('$') => i += 1,
            Token::Punct('*') => {
                out.push((path, None));
                return;
            }
            Token::Punct('{') => {
                let end = group_end(tokens, i) - 1;
                let mut start = i + 1;
                let mut depth = 0;
                for j in i + 1..=end {
                    match tokens[j] {
                        Token::Punct('{') => depth += 1,
                        Token::Punct('}') if j < end => depth -= 1,
                        Token::Punct(',') if depth == 0 => {
                            use_tree(&tokens[start..j], &path, out);
                            start = j + 1;
                        }
                        _ => {}
                    }
                }
                use_tree(&tokens[start..end], &path, out);
                return;
            }
            _ => i += 1,
        }
    }
    if path.len() > prefix.len() {
        // `a::b::{self}` binds `b`; any other leaf binds its last segment.
        if path.last().is_some_and(|s| s == "self") {
            path.pop();
        }
        let name = path.last().cloned();
        out.push((path, name));
    }
}

//! The circles of a directed graph: its strongly connected components of more than one node
//! (Tarjan's algorithm), each with one cycle through its first node for the message.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// A directed graph: each node's successors.
pub type Graph = BTreeMap<String, BTreeSet<String>>;

/// The components of more than one node, each sorted, in the order of their first node.
pub fn circles(graph: &Graph) -> Vec<Vec<String>> {
    let nodes: BTreeSet<&String> = graph.iter().flat_map(|(n, succ)| std::iter::once(n).chain(succ)).collect();
    let mut state = Tarjan { graph, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), out: Vec::new() };
    for node in nodes {
        if !state.index.contains_key(node) {
            state.visit(node);
        }
    }
    let mut out: Vec<Vec<String>> = state.out.into_iter().filter(|c| c.len() > 1).collect();
    for c in &mut out {
        c.sort();
    }
    out.sort();
    out
}

/// A shortest cycle from `circle`'s first node back to it, inside `circle`.
pub fn cycle_through(graph: &Graph, circle: &[String]) -> Vec<String> {
    let inside: BTreeSet<&String> = circle.iter().collect();
    let start = &circle[0];
    let mut came_from: BTreeMap<&String, &String> = BTreeMap::new();
    let mut queue = VecDeque::from([start]);
    while let Some(node) = queue.pop_front() {
        for next in graph.get(node).into_iter().flatten().filter(|n| inside.contains(n)) {
            if next == start {
                let mut path = vec![node.clone()];
                let mut at = node;
                while at != start {
                    at = came_from[at];
                    path.push(at.clone());
                }
                path.reverse();
                path.push(start.clone());
                return path;
            }
            if !came_from.contains_key(next) && next != start {
                came_from.insert(next, node);
                queue.push_back(next);
            }
        }
    }
    Vec::new()
}

struct Tarjan<'a> {
    graph: &'a Graph,
    index: BTreeMap<&'a String, usize>,
    low: BTreeMap<&'a String, usize>,
    stack: Vec<&'a String>,
    out: Vec<Vec<String>>,
}

impl<'a> Tarjan<'a> {
    fn visit(&mut self, node: &'a String) {
        let n = self.index.len();
        self.index.insert(node, n);
        self.low.insert(node, n);
        self.stack.push(node);
        for next in self.graph.get(node).into_iter().flatten() {
            if !self.index.contains_key(next) {
                self.visit(next);
                let low = self.low[node].min(self.low[next]);
                self.low.insert(node, low);
            } else if self.stack.contains(&next) {
                let low = self.low[node].min(self.index[next]);
                self.low.insert(node, low);
            }
        }
        if self.low[node] == self.index[node] {
            let mut component = Vec::new();
            while let Some(top) = self.stack.pop() {
                component.push(top.clone());
                if top == node {
                    break;
                }
            }
            self.out.push(component);
        }
    }
}

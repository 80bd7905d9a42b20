//! Connectivity to the sink (Eq. 9): a radio graph with an edge wherever two UAVs are within
//! r_c (weight: their distance), searched with Dijkstra from the sink: [`reach`] on a compact
//! adjacency array (every plan's scoring); [`reach_in_graph`], petgraph's Dijkstra on the
//! [`radio_graph`] the links, spanning trees and shield use, is the reference it is tested
//! against.

use crate::model::field::Vec2;
use petgraph::algo::dijkstra;
use petgraph::graph::{NodeIndex, UnGraph};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::VecDeque;
use std::ops::Add;

/// How one UAV reaches the sink.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reach {
    /// Whether a multi-hop path to the sink exists (c_i of Eq. 9).
    pub connected: bool,
    /// Radio hops on the shortest path (0 for the sink), `None` when disconnected.
    pub hops: Option<u32>,
    /// Length of the shortest path (m), `None` when disconnected.
    pub path_m: Option<f64>,
}

/// Dijkstra's cost: path length, then hop count as the tie-break, so one search gives both.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct PathCost {
    length: f64,
    hops: u32,
}

impl PartialOrd for PathCost {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(
            self.length
                .total_cmp(&other.length)
                .then(self.hops.cmp(&other.hops)),
        )
    }
}

impl Add for PathCost {
    type Output = PathCost;
    fn add(self, o: PathCost) -> PathCost {
        PathCost {
            length: self.length + o.length,
            hops: self.hops + o.hops,
        }
    }
}

/// The length of the link between UAVs at `a` and `b`, `None` when they are further apart than
/// r_c.
fn link_length(a: Vec2, b: Vec2, r_c: f64) -> Option<f64> {
    let d = a - b;
    crate::model::field::within(d.x, d.y, r_c, false).then(|| {
        let d2 = d.norm_squared();
        if d2.is_finite() {
            d2.sqrt()
        } else {
            d.x.hypot(d.y)
        }
    })
}

/// The radio graph: nodes are UAV indices, an edge joins i and j when d_ij <= r_c.
pub fn radio_graph(positions: &[Vec2], r_c: f64) -> UnGraph<(), f64> {
    let n = positions.len();
    let mut g = UnGraph::with_capacity(n, 4 * n);
    for _ in 0..n {
        g.add_node(());
    }
    for i in 0..n {
        for j in i + 1..n {
            if let Some(len) = link_length(positions[i], positions[j], r_c) {
                g.add_edge(NodeIndex::new(i), NodeIndex::new(j), len);
            }
        }
    }
    g
}

/// Every UAV's path to the sink in a radio graph, by petgraph's Dijkstra: the second method
/// [`reach`] is tested against.
pub fn reach_in_graph(graph: &UnGraph<(), f64>, sink: usize) -> Vec<Reach> {
    let costs = dijkstra(graph, NodeIndex::new(sink), None, |e| PathCost {
        length: *e.weight(),
        hops: 1,
    });
    (0..graph.node_count())
        .map(|i| match costs.get(&NodeIndex::new(i)) {
            Some(c) => Reach {
                connected: true,
                hops: Some(c.hops),
                path_m: Some(c.length),
            },
            None => Reach {
                connected: false,
                hops: None,
                path_m: None,
            },
        })
        .collect()
}

/// Every UAV's path to the sink, from positions: the same answer as [`reach_in_graph`] on
/// [`radio_graph`], bit for bit, without building a petgraph graph or hashing its scores (the
/// scoring of every plan runs this; at N = 200 the graph and the hash map cost more than the
/// search).
///
/// It is the same search in the same order: petgraph lists an undirected node's edges newest
/// first, outgoing then incoming, which for edges added as (i, j), i < j, in row order is the
/// neighbours in descending index; the queue is a binary heap with petgraph's `MinScored`
/// order, fed the same pushes. So equal-cost ties (lattices, UAVs at one point) settle in the
/// same order and every float sum is the same.
pub fn reach(positions: &[Vec2], r_c: f64, sink: usize) -> Vec<Reach> {
    let n = positions.len();
    // Neighbours in descending index with the link lengths radio_graph computes, as one array.
    let mut edges: Vec<(u32, u32, f64)> = Vec::with_capacity(4 * n);
    for i in (0..n).rev() {
        for j in (i + 1..n).rev() {
            if let Some(len) = link_length(positions[i], positions[j], r_c) {
                edges.push((i as u32, j as u32, len));
            }
        }
    }
    let mut start = vec![0usize; n + 1];
    for &(i, j, _) in &edges {
        start[i as usize + 1] += 1;
        start[j as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut adjacent = vec![(0usize, 0.0f64); 2 * edges.len()];
    // Edges come in descending (i, j): node i receives j (descending) when its own row is
    // reached, and node j receives i in descending i afterwards, as in petgraph's lists.
    for &(i, j, len) in &edges {
        let (i, j) = (i as usize, j as usize);
        adjacent[fill[i]] = (j, len);
        fill[i] += 1;
        adjacent[fill[j]] = (i, len);
        fill[j] += 1;
    }
    let mut score: Vec<Option<PathCost>> = vec![None; n];
    let mut settled = vec![false; n];
    let mut queue = std::collections::BinaryHeap::new();
    if sink < n {
        score[sink] = Some(PathCost::default());
        queue.push(Queued(PathCost::default(), sink));
    }
    while let Some(Queued(cost, node)) = queue.pop() {
        if settled[node] {
            continue;
        }
        for &(next, len) in &adjacent[start[node]..start[node + 1]] {
            if settled[next] {
                continue;
            }
            let c = cost
                + PathCost {
                    length: len,
                    hops: 1,
                };
            // PathCost's order is total (`total_cmp` on lengths), so this is "not shorter".
            if score[next].is_some_and(|old| c >= old) {
                continue;
            }
            score[next] = Some(c);
            queue.push(Queued(c, next));
        }
        settled[node] = true;
    }
    score
        .into_iter()
        .map(|c| Reach {
            connected: c.is_some(),
            hops: c.map(|c| c.hops),
            path_m: c.map(|c| c.length),
        })
        .collect()
}

/// A node in [`reach`]'s queue, ordered as petgraph's `MinScored` (the least cost first; a
/// cost that is not comparable, NaN, last).
#[derive(Clone, Copy)]
struct Queued(PathCost, usize);

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Queued {}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        let (a, b) = (&self.0, &other.0);
        if a == b {
            Ordering::Equal
        } else if a < b {
            Ordering::Greater
        } else if a > b {
            Ordering::Less
        } else if a.ne(a) && b.ne(b) {
            Ordering::Equal
        } else if a.ne(a) {
            Ordering::Less
        } else {
            Ordering::Greater
        }
    }
}

/// C of Eq. 9: how many UAVs reach the sink.
pub fn connected_count(reach: &[Reach]) -> usize {
    reach.iter().filter(|r| r.connected).count()
}

/// The radio links (i < j) of a set of positions, for maps and dashboards.
pub fn links(positions: &[Vec2], r_c: f64) -> Vec<(usize, usize)> {
    let g = radio_graph(positions, r_c);
    g.edge_indices()
        .filter_map(|e| g.edge_endpoints(e))
        .map(|(a, b)| (a.index().min(b.index()), a.index().max(b.index())))
        .collect()
}

/// Which spanning tree of the radio graph [`spanning_tree`] builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TreeKind {
    /// Minimum spanning tree of the sink's component (Prim from the sink): the longest tree
    /// edge is as short as possible, so the cones leave the most slack. Default.
    #[default]
    MinSpanning,
    /// Breadth-first tree from the sink (fewest hops; edges are often near r_c).
    Bfs,
}

/// A spanning tree of the sink's component of the radio graph (edges with d <= r_c).
pub struct SpanningTree {
    /// Each UAV's parent toward the sink; `None` for the sink and for UAVs outside its component.
    pub parent: Vec<Option<usize>>,
}

/// A spanning tree of the sink's component: the convex planner's connectivity cones run along
/// it, and the general policy reads each UAV's parent from it.
pub fn spanning_tree(positions: &[Vec2], r_c: f64, sink: usize, kind: TreeKind) -> SpanningTree {
    let n = positions.len();
    let mut parent = vec![None; n];
    if sink >= n {
        return SpanningTree { parent };
    }
    let r2 = r_c * r_c;
    let d2 = |a: usize, b: usize| (positions[a] - positions[b]).norm_squared();
    let mut in_tree = vec![false; n];
    in_tree[sink] = true;
    match kind {
        TreeKind::Bfs => {
            let graph = radio_graph(positions, r_c);
            let mut queue = VecDeque::from([sink]);
            while let Some(a) = queue.pop_front() {
                let mut nbrs: Vec<usize> = graph
                    .neighbors(petgraph::graph::NodeIndex::new(a))
                    .map(|x| x.index())
                    .collect();
                nbrs.sort_unstable();
                for b in nbrs {
                    if !in_tree[b] {
                        in_tree[b] = true;
                        parent[b] = Some(a);
                        queue.push_back(b);
                    }
                }
            }
        }
        TreeKind::MinSpanning => {
            // Prim, O(N^2): best[k] = (squared distance, tree node) of k's cheapest link.
            let mut best: Vec<(f64, usize)> = (0..n).map(|k| (d2(k, sink), sink)).collect();
            loop {
                let next = (0..n)
                    .filter(|&k| !in_tree[k] && best[k].0 <= r2)
                    .min_by(|&a, &b| best[a].0.total_cmp(&best[b].0));
                let Some(k) = next else { break };
                in_tree[k] = true;
                parent[k] = Some(best[k].1);
                for m in 0..n {
                    if !in_tree[m] {
                        let dm = d2(m, k);
                        if dm < best[m].0 {
                            best[m] = (dm, k);
                        }
                    }
                }
            }
        }
    }
    SpanningTree { parent }
}

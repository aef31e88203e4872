//! The register pressure of the device's step loop, counted from naga's IR of the generated WGSL
//! for the default model (issue 16, item 4). No adapter needed.
//!
//! Two numbers, both in 32-bit scalars per invocation:
//! - **held**: every scalar of the module's private variables and of the entry point's function
//!   locals — what the loop keeps between statements if nothing is ever recomputed or reloaded
//!   (an upper bound on the live values at any point of the loop);
//! - **peak live**: a liveness estimate over the step loop's body, every call inlined and every
//!   branch taken in order (as lavapipe executes them, masked). A scalar of a variable (an element
//!   of a private array, a field of a local struct) is live from its definition to its last read;
//!   one read in the loop before any write there is live at the loop's head, hence through the whole
//!   body if the loop never writes it (the parameters) or from its last write to the body's end
//!   otherwise (carried to the next iteration). An SSA value (a `let`, a call's result, an
//!   intermediate) is live from its evaluation to its last use. Loads do not count as values of
//!   their own: a loaded element stays live in its variable until the load's last use. The peak is
//!   the largest sum over the body's positions.
//!
//! The estimate ignores loops inside the body (each counted once; none hold values across their
//! own iterations that the body does not already count) and treats a dynamically indexed access as
//! touching the whole array (only the slip table's lookup does that, from the storage buffer).
//! A hardware GPU compiler can beat it by rematerialising cheap values or sinking loads; a value it
//! cannot drop costs a register or a spill. NVIDIA caps a thread at 255 32-bit registers.
//!
//! Run: `cargo test --release -- shader_profile --ignored --nocapture`.

use std::collections::HashMap;

use naga::{Expression, Handle, Statement, TypeInner};
use sweep::integrate::gpu::layout::{DeviceLayout, ShaderVariant};
use sweep::integrate::gpu::shader::module_source;
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, Scenario, SteadySettings};

/// Scalars of a type (bool and u32 count as one 32-bit register; pointers as none).
fn width(types: &naga::UniqueArena<naga::Type>, inner: &TypeInner) -> usize {
    match inner {
        TypeInner::Scalar(_) | TypeInner::Atomic(_) => 1,
        TypeInner::Vector { size, .. } => *size as usize,
        TypeInner::Matrix { columns, rows, .. } => *columns as usize * *rows as usize,
        TypeInner::Array { base, size, .. } => match size {
            naga::ArraySize::Constant(n) => n.get() as usize * width(types, &types[*base].inner),
            _ => 0,
        },
        TypeInner::Struct { members, .. } => members
            .iter()
            .map(|m| width(types, &types[m.ty].inner))
            .sum(),
        _ => 0,
    }
}

/// A variable of the trace: a private global, or a local of one inlined call.
#[derive(Clone, Copy, Debug, Hash, PartialEq, Eq)]
enum Var {
    Global(Handle<naga::GlobalVariable>),
    Local(usize, Handle<naga::LocalVariable>),
}

/// What a pointer expression designates: scalars `start..start + len` of a variable.
#[derive(Clone, Copy, Debug)]
struct Place {
    var: Var,
    start: usize,
    len: usize,
}

/// A live item: one scalar of a variable, or one SSA value (call instance, expression).
#[derive(Clone, Copy, Debug, Hash, PartialEq, Eq)]
enum Item {
    Scalar(Var, usize),
    Value(usize, Handle<Expression>),
}

/// A resolved operand: nothing (an immediate), a value, or what a load reads.
#[derive(Clone, Copy, Debug)]
enum Operand {
    None,
    Value(usize, Handle<Expression>, usize),
    Loaded(Place),
    Pointer(Place),
}

/// One inlined call: its instance number, function and argument bindings.
struct Frame<'a> {
    id: usize,
    func: &'a naga::Function,
    info: &'a naga::valid::FunctionInfo,
    args: Vec<Operand>,
    arg_consts: Vec<Option<i64>>,
}

struct Tracer<'a> {
    module: &'a naga::Module,
    info: &'a naga::valid::ModuleInfo,
    pos: usize,
    next_frame: usize,
    /// (position, item, width, is_def)
    events: Vec<(usize, Item, usize, bool)>,
    /// The step loop's positions, [start, end).
    step_loop: Option<(usize, usize)>,
    loop_depth: usize,
    /// Names for the report.
    var_names: HashMap<Var, String>,
    /// The last call's result per frame (CallResult expressions).
    call_result: HashMap<(usize, Handle<Expression>), Operand>,
}

impl<'a> Tracer<'a> {
    fn const_of(&self, f: &Frame<'a>, e: Handle<Expression>) -> Option<i64> {
        self.const_in(&f.func.expressions, e, Some(f))
    }

    fn const_in(
        &self,
        arena: &naga::Arena<Expression>,
        e: Handle<Expression>,
        f: Option<&Frame<'a>>,
    ) -> Option<i64> {
        match &arena[e] {
            Expression::Literal(l) => match l {
                naga::Literal::U32(v) => Some(*v as i64),
                naga::Literal::I32(v) => Some(*v as i64),
                naga::Literal::AbstractInt(v) => Some(*v),
                _ => None,
            },
            Expression::Constant(c) => {
                let init = self.module.constants[*c].init;
                self.const_in(&self.module.global_expressions, init, None)
            }
            Expression::FunctionArgument(i) => f.and_then(|f| f.arg_consts[*i as usize]),
            Expression::Binary { op, left, right } => {
                let (a, b) = (
                    self.const_in(arena, *left, f)?,
                    self.const_in(arena, *right, f)?,
                );
                match op {
                    naga::BinaryOperator::Add => Some(a + b),
                    naga::BinaryOperator::Subtract => Some(a - b),
                    naga::BinaryOperator::Multiply => Some(a * b),
                    _ => None,
                }
            }
            Expression::As { expr, .. } => self.const_in(arena, *expr, f),
            _ => None,
        }
    }

    fn ty_inner(&self, f: &Frame<'a>, e: Handle<Expression>) -> &'a TypeInner {
        f.info[e].ty.inner_with(&self.module.types)
    }

    /// The type a pointer expression points to (for widths and offsets).
    fn pointee(&self, f: &Frame<'a>, e: Handle<Expression>) -> Option<&'a TypeInner> {
        match self.ty_inner(f, e) {
            TypeInner::Pointer { base, .. } => Some(&self.module.types[*base].inner),
            TypeInner::ValuePointer { .. } => None,
            _ => None,
        }
    }

    /// Resolves an expression of frame `f` to an operand.
    fn operand(&mut self, f: &Frame<'a>, e: Handle<Expression>) -> Operand {
        let module = self.module;
        let types = &module.types;
        match &f.func.expressions[e] {
            Expression::Literal(_)
            | Expression::Constant(_)
            | Expression::Override(_)
            | Expression::ZeroValue(_) => Operand::None,
            Expression::FunctionArgument(i) => f.args[*i as usize],
            Expression::GlobalVariable(g) => {
                let gv = &module.global_variables[*g];
                if gv.space != naga::AddressSpace::Private {
                    return Operand::None; // storage, uniform: memory, not registers
                }
                let var = Var::Global(*g);
                self.var_names
                    .entry(var)
                    .or_insert_with(|| gv.name.clone().unwrap_or_default());
                Operand::Pointer(Place {
                    var,
                    start: 0,
                    len: width(types, &types[gv.ty].inner),
                })
            }
            Expression::LocalVariable(l) => {
                let lv = &f.func.local_variables[*l];
                let var = Var::Local(f.id, *l);
                let fname = f.func.name.clone().unwrap_or_default();
                self.var_names.entry(var).or_insert_with(|| {
                    format!("{}::{}", fname, lv.name.clone().unwrap_or_default())
                });
                Operand::Pointer(Place {
                    var,
                    start: 0,
                    len: width(types, &types[lv.ty].inner),
                })
            }
            Expression::AccessIndex { base, .. } | Expression::Access { base, .. }
                if matches!(self.operand(f, *base), Operand::Pointer(_)) =>
            {
                let Operand::Pointer(p) = self.operand(f, *base) else {
                    unreachable!()
                };
                let index = match &f.func.expressions[e] {
                    Expression::AccessIndex { index, .. } => Some(*index as i64),
                    Expression::Access { index, .. } => self.const_of(f, *index),
                    _ => unreachable!(),
                };
                let Some(inner) = self.pointee(f, *base) else {
                    return Operand::Pointer(p);
                };
                match (inner, index) {
                    (TypeInner::Array { base: el, .. }, Some(i)) => {
                        let w = width(types, &types[*el].inner);
                        Operand::Pointer(Place {
                            var: p.var,
                            start: p.start + i as usize * w,
                            len: w,
                        })
                    }
                    (TypeInner::Vector { .. }, Some(i)) => Operand::Pointer(Place {
                        var: p.var,
                        start: p.start + i as usize,
                        len: 1,
                    }),
                    (TypeInner::Struct { members, .. }, Some(i)) => {
                        let off: usize = members[..i as usize]
                            .iter()
                            .map(|m| width(types, &types[m.ty].inner))
                            .sum();
                        let w = width(types, &types[members[i as usize].ty].inner);
                        Operand::Pointer(Place {
                            var: p.var,
                            start: p.start + off,
                            len: w,
                        })
                    }
                    _ => Operand::Pointer(p), // a dynamic index: the whole array
                }
            }
            Expression::Load { pointer } => match self.operand(f, *pointer) {
                Operand::Pointer(p) => Operand::Loaded(p),
                _ => Operand::None, // a storage or uniform load: an SSA value, counted at Emit
            },
            Expression::CallResult(_) => {
                *self.call_result.get(&(f.id, e)).unwrap_or(&Operand::None)
            }
            _ => {
                let w = width(types, self.ty_inner(f, e));
                Operand::Value(f.id, e, w)
            }
        }
    }

    fn use_operand(&mut self, op: Operand) {
        match op {
            Operand::Value(id, e, w) if w > 0 => {
                self.events.push((self.pos, Item::Value(id, e), w, false))
            }
            Operand::Loaded(p) => {
                for s in p.start..p.start + p.len {
                    self.events
                        .push((self.pos, Item::Scalar(p.var, s), 1, false));
                }
            }
            _ => {}
        }
    }

    fn use_expr(&mut self, f: &Frame<'a>, e: Handle<Expression>) {
        let op = self.operand(f, e);
        self.use_operand(op);
    }

    /// The operands an expression reads when it is evaluated.
    fn operands(e: &Expression) -> Vec<Handle<Expression>> {
        match e {
            Expression::Compose { components, .. } => components.clone(),
            Expression::Access { base, index } => vec![*base, *index],
            Expression::AccessIndex { base, .. } => vec![*base],
            Expression::Splat { value, .. } => vec![*value],
            Expression::Swizzle { vector, .. } => vec![*vector],
            Expression::Unary { expr, .. } => vec![*expr],
            Expression::Binary { left, right, .. } => vec![*left, *right],
            Expression::Select {
                condition,
                accept,
                reject,
            } => vec![*condition, *accept, *reject],
            Expression::Relational { argument, .. } => vec![*argument],
            Expression::Math {
                arg,
                arg1,
                arg2,
                arg3,
                ..
            } => std::iter::once(*arg)
                .chain(arg1.iter().copied())
                .chain(arg2.iter().copied())
                .chain(arg3.iter().copied())
                .collect(),
            Expression::As { expr, .. } => vec![*expr],
            _ => vec![],
        }
    }

    fn emit(&mut self, f: &Frame<'a>, e: Handle<Expression>) {
        self.pos += 1;
        let expr = &f.func.expressions[e];
        if matches!(expr, Expression::Load { .. }) {
            // Storage/uniform loads are values; private loads are their variable's scalars.
            if let Operand::None = self.operand(f, e) {
                let w = width(&self.module.types, self.ty_inner(f, e));
                if w > 0 {
                    self.events.push((self.pos, Item::Value(f.id, e), w, true));
                }
            }
            return;
        }
        match self.operand(f, e) {
            Operand::Value(id, h, w) => {
                for o in Self::operands(expr) {
                    self.use_expr(f, o);
                }
                if w > 0 {
                    self.events.push((self.pos, Item::Value(id, h), w, true));
                }
            }
            Operand::Pointer(_) => {
                // An access chain: its dynamic index is read.
                if let Expression::Access { index, .. } = expr {
                    self.use_expr(f, *index);
                }
            }
            _ => {}
        }
    }

    fn store(&mut self, f: &Frame<'a>, pointer: Handle<Expression>, value: Handle<Expression>) {
        self.use_expr(f, value);
        self.pos += 1;
        if let Operand::Pointer(p) = self.operand(f, pointer) {
            for s in p.start..p.start + p.len {
                self.events
                    .push((self.pos, Item::Scalar(p.var, s), 1, true));
            }
        }
    }

    fn block(&mut self, f: &Frame<'a>, block: &naga::Block) {
        for st in block.iter() {
            self.statement(f, st);
        }
    }

    fn statement(&mut self, f: &Frame<'a>, st: &Statement) {
        match st {
            Statement::Emit(range) => {
                for e in range.clone() {
                    self.emit(f, e);
                }
            }
            Statement::Block(b) => self.block(f, b),
            Statement::If {
                condition,
                accept,
                reject,
            } => {
                self.use_expr(f, *condition);
                self.block(f, accept);
                self.block(f, reject);
            }
            Statement::Switch { selector, cases } => {
                self.use_expr(f, *selector);
                for c in cases {
                    self.block(f, &c.body);
                }
            }
            Statement::Loop {
                body,
                continuing,
                break_if,
            } => {
                let is_step_loop = f.id == 0 && self.loop_depth == 1;
                self.loop_depth += usize::from(f.id == 0);
                let start = self.pos;
                self.block(f, body);
                self.block(f, continuing);
                if let Some(b) = break_if {
                    self.use_expr(f, *b);
                }
                self.pos += 1;
                if is_step_loop && self.step_loop.is_none() {
                    self.step_loop = Some((start, self.pos));
                }
                self.loop_depth -= usize::from(f.id == 0);
            }
            Statement::Return { value: Some(v) } => self.use_expr(f, *v),
            Statement::Store { pointer, value } => self.store(f, *pointer, *value),
            Statement::Atomic { value, .. } => self.use_expr(f, *value),
            Statement::Call {
                function,
                arguments,
                result,
            } => {
                let callee = &self.module.functions[*function];
                let args: Vec<Operand> = arguments.iter().map(|a| self.operand(f, *a)).collect();
                let arg_consts = arguments.iter().map(|a| self.const_of(f, *a)).collect();
                self.next_frame += 1;
                let frame = Frame {
                    id: self.next_frame,
                    func: callee,
                    info: &self.info[*function],
                    args,
                    arg_consts,
                };
                self.block(&frame, &callee.body);
                self.pos += 1;
                if let Some(r) = result {
                    let w = callee
                        .result
                        .as_ref()
                        .map(|r| width(&self.module.types, &self.module.types[r.ty].inner))
                        .unwrap_or(0);
                    let op = Operand::Value(f.id, *r, w);
                    self.call_result.insert((f.id, *r), op);
                    self.events.push((self.pos, Item::Value(f.id, *r), w, true));
                }
            }
            _ => {}
        }
    }
}

/// The profile: held scalars by variable, the peak live count and what is live there.
struct Profile {
    held: Vec<(String, usize)>,
    peak: usize,
    peak_parts: Vec<(String, usize)>,
}

fn profile(src: &str) -> Profile {
    let module = naga::front::wgsl::parse_str(src).expect("parses");
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .expect("validates");
    let (ep_index, ep) = module
        .entry_points
        .iter()
        .enumerate()
        .find(|(_, e)| e.name == "integrate")
        .expect("integrate entry point");
    let types = &module.types;
    let mut held: Vec<(String, usize)> = module
        .global_variables
        .iter()
        .filter(|(_, g)| g.space == naga::AddressSpace::Private)
        .map(|(_, g)| {
            (
                g.name.clone().unwrap_or_default(),
                width(types, &types[g.ty].inner),
            )
        })
        .chain(ep.function.local_variables.iter().map(|(_, l)| {
            (
                format!("integrate::{}", l.name.clone().unwrap_or_default()),
                width(types, &types[l.ty].inner),
            )
        }))
        .collect();
    held.sort_by(|a, b| b.1.cmp(&a.1));

    let mut t = Tracer {
        module: &module,
        info: &info,
        pos: 0,
        next_frame: 0,
        events: vec![],
        step_loop: None,
        loop_depth: 0,
        var_names: HashMap::new(),
        call_result: HashMap::new(),
    };
    let root = Frame {
        id: 0,
        func: &ep.function,
        info: info.get_entry_point(ep_index),
        args: vec![Operand::None; ep.function.arguments.len()],
        arg_consts: vec![None; ep.function.arguments.len()],
    };
    t.block(&root, &ep.function.body);
    let (a, b) = t
        .step_loop
        .expect("the step loop (a loop inside the outer loop)");

    // Per item: its defs and uses, in order.
    let mut by_item: HashMap<Item, (usize, Vec<(usize, bool)>)> = HashMap::new();
    for &(p, item, w, def) in &t.events {
        let e = by_item.entry(item).or_insert((w, vec![]));
        e.1.push((p, def));
    }
    let mut delta = vec![0i64; b - a + 2];
    let mut intervals: Vec<(Item, usize, usize, usize)> = vec![];
    for (item, (w, ev)) in &by_item {
        let inside: Vec<&(usize, bool)> = ev.iter().filter(|(p, _)| *p >= a && *p < b).collect();
        let used_after = ev.iter().any(|(p, d)| *p >= b && !d);
        let defined_before = ev.iter().any(|(p, d)| *p < a && *d);
        let first_inside_is_use = inside.first().is_some_and(|(_, d)| !d);
        let live_in = first_inside_is_use || (inside.is_empty() && defined_before && used_after);
        let last_use = inside.iter().rev().find(|(_, d)| !d).map(|(p, _)| *p);
        let last_def = inside.iter().rev().find(|(_, d)| *d).map(|(p, _)| *p);
        let first_def = inside.iter().find(|(_, d)| *d).map(|(p, _)| *p);
        let mut push = |from: usize, to: usize| {
            if to >= from {
                intervals.push((*item, *w, from, to));
            }
        };
        if live_in {
            match last_def {
                None => push(a, b),
                Some(d) => {
                    push(a, last_use.unwrap_or(a));
                    push(d, b);
                }
            }
        } else if let Some(d) = first_def {
            if let Some(u) = last_use.filter(|u| *u > d) {
                push(d, u);
            }
            // Defined in the loop and read after it, or read at the next iteration's start.
            if used_after {
                push(last_def.unwrap_or(d), b);
            }
        }
    }
    // One item's intervals merged where they overlap (a scalar live into the loop and again from
    // its last write counts once where both hold).
    intervals.sort_by_key(|&(item, _, from, _)| (format!("{item:?}"), from));
    let mut merged: Vec<(Item, usize, usize, usize)> = vec![];
    for iv in intervals {
        match merged.last_mut() {
            Some(last) if last.0 == iv.0 && iv.2 <= last.3 + 1 => last.3 = last.3.max(iv.3),
            _ => merged.push(iv),
        }
    }
    let intervals = merged;
    for &(_, w, from, to) in &intervals {
        delta[from - a] += w as i64;
        delta[to - a + 1] -= w as i64;
    }
    let mut live = 0i64;
    let (mut peak, mut at) = (0i64, a);
    for (i, d) in delta.iter().enumerate() {
        live += d;
        if live > peak {
            peak = live;
            at = a + i;
        }
    }
    let mut parts: HashMap<String, usize> = HashMap::new();
    for &(item, w, from, to) in &intervals {
        if from <= at && at <= to {
            let name = match item {
                Item::Scalar(v, _) => t.var_names.get(&v).cloned().unwrap_or_default(),
                Item::Value(..) => "SSA values (lets, call results, intermediates)".into(),
            };
            *parts.entry(name).or_default() += w;
        }
    }
    let mut peak_parts: Vec<(String, usize)> = parts.into_iter().collect();
    peak_parts.sort_by(|a, b| b.1.cmp(&a.1));
    Profile {
        held,
        peak: peak as usize,
        peak_parts,
    }
}

fn default_source() -> String {
    let inst = Instance::prepare(
        &DrivelineParams::default(),
        &Scenario::Steady(SteadySettings::default()),
    )
    .expect("the default model");
    module_source(&DeviceLayout::of(&inst), ShaderVariant::PrivateParams)
}

/// Prints the profile of the default model's step loop; the counts must be consistent (the peak
/// within what the loop holds plus its SSA values, the state, its stages and the parameters held).
#[test]
#[ignore = "a profile to read (issue 16 item 4), not a check: run with --ignored --nocapture"]
fn live_values_of_the_step_loop() {
    let p = profile(&default_source());
    let held: usize = p.held.iter().map(|h| h.1).sum();
    println!("held scalars (private variables + integrate's locals): {held}");
    for (name, w) in &p.held {
        println!("  {w:5}  {name}");
    }
    println!("peak live scalars in the step loop: {}", p.peak);
    for (name, w) in &p.peak_parts {
        println!("  {w:5}  {name}");
    }
    let at_peak_vars: usize = p
        .peak_parts
        .iter()
        .filter(|(n, _)| !n.starts_with("SSA"))
        .map(|x| x.1)
        .sum();
    assert!(
        at_peak_vars <= held,
        "live variable scalars {at_peak_vars} > held {held}"
    );
    assert!(p.peak > 0);
}

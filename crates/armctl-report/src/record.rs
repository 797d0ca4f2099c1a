//! A run's rows recorded as the loop logs them, on a second thread.
//!
//! `armctl run` spends most of its time outside the simulation on
//! formatting `trajectory.csv` (zmij's shortest round-trip text, about 117
//! instructions a value), writing it (2 MB for the 5 s open loop) and the
//! summary's metrics (a pass over the rows). [`record`] does all three
//! while the loop runs: the loop's thread only copies each logged row into
//! a block of [`BLOCK_ROWS`] rows and hands full blocks (the first row
//! alone, at once) to a recording thread, which encodes them (the CSV's
//! text, a value that repeats copied rather than formatted again, or the
//! `.npy` records and the chosen columns of the scenario's `[output]`:
//! [`TrajectoryLayout`]), writes them (into the run's output directory, or
//! keeps the text in memory), pushes the rows through a
//! [`MetricsAccumulator`] and, if asked, keeps them as a [`Trace`] (for the
//! plots), and hands the blocks back to be filled again. Once its loop has
//! ended, the loop's thread encodes the blocks the recording thread has not
//! reached yet, from the last one back; the recording thread writes them
//! after its own, in order. With a second core free, what is left after the
//! loop ends is the last block.
//!
//! The results are those of the loop's trace written afterwards, bit for
//! bit: the same text as [`Trace::write_csv`] (the same rows formatted in
//! the same order) and the same metrics as [`Metrics::of`] (which is the
//! same accumulator over the same rows in the same order); tests check
//! both.
//!
//! Writing into a directory, the recording thread begins the output
//! ([`OutputDir::begin`]: the directory marked incomplete, an earlier
//! output's files removed) when the first row comes, so a run refused
//! before its loop starts (its reference or actuator invalid) touches
//! nothing, while a run interrupted after leaves the directory visibly
//! incomplete.

use crate::output::OutputDir;
use crate::{Error, Result, RUN_FILES};
use armctl::metrics::{MetricSettings, Metrics, MetricsAccumulator};
use armctl::scenario::{Scenario, TrajectoryFormat};
use armctl::sim::{csv_header, Trace, TraceRow};
use std::io::Write as _;
use std::path::Path;
use std::sync::mpsc;

/// Rows per block handed from the loop's thread to the recording thread
/// (256 rows of 29 numbers: 59 KB of numbers, about 0.12 ms of formatting,
/// so the recording ends that long after the loop when it keeps up).
pub const BLOCK_ROWS: usize = 256;

/// Room reserved per value and its comma in CSV text kept in memory (most
/// take fewer; the text grows if needed).
const CSV_BYTES_PER_VALUE: usize = 20;

/// Where [`record`] puts `trajectory.csv`.
#[derive(Debug, Clone, Copy)]
pub enum CsvTarget<'a> {
    /// In memory ([`RecordedCsv::Text`]).
    Memory,
    /// Into the output directory of `armctl run` at `dir`, begun as
    /// [`OutputDir::begin`] with [`RUN_FILES`] and the run's `inputs`
    /// ([`RecordedCsv::Written`]), as `layout` says (the scenario's
    /// `[output]`: `trajectory.csv` or `trajectory.npy`, its columns).
    Run {
        /// The output directory.
        dir: &'a Path,
        /// The files the run read (refused as outputs).
        inputs: &'a [&'a Path],
        /// The trajectory file's format and columns.
        layout: &'a TrajectoryLayout,
    },
}

/// `trajectory.csv` as [`record`] left it.
#[derive(Debug)]
pub enum RecordedCsv {
    /// The whole text (kept in memory, or no row came so no output was
    /// begun).
    Text(Vec<u8>),
    /// Written into the output directory, begun for it; or the error that
    /// stopped beginning it or writing the file (the partial file removed).
    Written(Result<OutputDir>),
}

/// A run's rows as [`record`] recorded them.
#[derive(Debug)]
pub struct Recording {
    /// `trajectory.csv`: the header and a line per row, the bytes
    /// [`Trace::write_csv`] writes for the same rows.
    pub csv: RecordedCsv,
    /// The rows, if [`record`] was asked to keep them.
    pub trace: Option<Trace>,
    /// Rows recorded.
    pub rows: usize,
    /// Time of the last row (s; 0 if there is none), as
    /// [`Trace::last_time`].
    pub last_time: f64,
    /// Blocks of [`BLOCK_ROWS`] rows (the last one fewer) that the loop's
    /// thread encoded itself after its loop ended, because the recording
    /// thread had not reached them.
    pub helped_blocks: usize,
    /// The layout `csv` is encoded in: the scenario's for
    /// [`CsvTarget::Run`], the default CSV of every column for
    /// [`CsvTarget::Memory`].
    layout: TrajectoryLayout,
    accumulator: MetricsAccumulator,
}

impl Recording {
    /// The metrics of the recorded rows ([`Metrics::of`] of their trace
    /// with the default settings, as `summary.json` has them).
    pub fn metrics(&self, completed: bool) -> Metrics {
        self.accumulator.clone().finish(completed)
    }

    /// The layout [`Recording::csv`] is encoded in.
    pub fn layout(&self) -> &TrajectoryLayout {
        &self.layout
    }
}

/// The CSV lines of whole rows, the bytes of [`armctl::sim::append_csv_rows`]
/// (zmij's shortest round-trip text, NaN as "NaN"), with less formatting:
/// a value whose bits are those of the same column in the row before, or
/// of the earlier column it repeated in the first row of the call (its
/// alias: `q_meas` of an ideal sensor is `q`), gets that value's text
/// copied instead of formatted again. The same bits give the same text, so
/// the bytes cannot differ; the first row of each call is formatted whole.
struct RowFormatter {
    width: usize,
    /// The row before's bits, by column.
    bits: Vec<u64>,
    /// Where the row before's text (and, up to the column being written,
    /// this row's) is in the output: start and length, by column.
    spans: Vec<(usize, usize)>,
    /// By column, the first earlier column with the same bits in the first
    /// row of the call (itself if none).
    alias: Vec<usize>,
    zmij: zmij::Buffer,
}

impl RowFormatter {
    fn new(width: usize) -> Self {
        RowFormatter {
            width,
            bits: vec![0; width],
            spans: vec![(0, 0); width],
            alias: (0..width).collect(),
            zmij: zmij::Buffer::new(),
        }
    }

    /// Appends the lines of `values`, whole rows, to `out`.
    fn append(&mut self, values: &[f64], out: &mut Vec<u8>) {
        let width = self.width;
        assert_eq!(values.len() % width, 0, "whole rows");
        let mut rows = values.chunks_exact(width);
        let Some(first) = rows.next() else { return };
        for (j, v) in first.iter().enumerate() {
            if j > 0 {
                out.push(b',');
            }
            let start = out.len();
            out.extend_from_slice(self.zmij.format(*v).as_bytes());
            self.bits[j] = v.to_bits();
            self.spans[j] = (start, out.len() - start);
            self.alias[j] = (0..j).find(|&k| self.bits[k] == self.bits[j]).unwrap_or(j);
        }
        out.push(b'\n');
        let bits = &mut self.bits[..width];
        let spans = &mut self.spans[..width];
        let alias = &self.alias[..width];
        for row in rows {
            let row = &row[..width];
            // A row's text is at most 25 bytes a value with its comma: no
            // growth inside the row.
            out.reserve(width * 25 + 1);
            for j in 0..width {
                if j > 0 {
                    out.push(b',');
                }
                let v = row[j];
                let new_bits = v.to_bits();
                let start = out.len();
                let (s, len) = if new_bits == bits[j] {
                    spans[j]
                } else if alias[j] != j && new_bits == row[alias[j]].to_bits() {
                    // The alias is an earlier column: its span is this
                    // row's already.
                    spans[alias[j]]
                } else {
                    out.extend_from_slice(self.zmij.format(v).as_bytes());
                    bits[j] = new_bits;
                    spans[j] = (start, out.len() - start);
                    continue;
                };
                out.extend_from_within(s..s + len);
                bits[j] = new_bits;
                spans[j] = (start, len);
            }
            out.push(b'\n');
        }
    }
}

/// What a run's trajectory file holds: its format and columns
/// (`[output]` of the scenario, `docs/SCENARIOS.md`), and the encoding of
/// whole rows of every column into it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryLayout {
    format: TrajectoryFormat,
    /// Indices of the file's columns among the arm's; `None`: every column.
    columns: Option<Vec<usize>>,
    /// The file's column names, in its order.
    names: Vec<String>,
    /// Every column of the arm.
    width: usize,
}

impl TrajectoryLayout {
    /// The default: `trajectory.csv`, every column of an arm of `joints`
    /// joints.
    pub fn csv(joints: usize) -> Self {
        let names = armctl::sim::column_names(joints);
        TrajectoryLayout {
            format: TrajectoryFormat::Csv,
            columns: None,
            width: names.len(),
            names,
        }
    }

    /// The layout `scenario`'s `[output]` asks for.
    pub fn of(scenario: &Scenario) -> Result<Self> {
        let joints = scenario.joints();
        let all = armctl::sim::column_names(joints);
        let output = &scenario.spec.output;
        let indices = output.column_indices(joints)?;
        let every = output.columns.is_none();
        Ok(TrajectoryLayout {
            format: output.trajectory,
            names: indices.iter().map(|&i| all[i].clone()).collect(),
            columns: (!every).then_some(indices),
            width: all.len(),
        })
    }

    /// The file's name in a run's directory.
    pub fn file_name(&self) -> &'static str {
        match self.format {
            TrajectoryFormat::Csv => "trajectory.csv",
            TrajectoryFormat::Npy => "trajectory.npy",
        }
    }

    /// The file's beginning: the CSV's header line, or the `.npy` header
    /// for `rows` rows (always the same length, so that it can be
    /// rewritten with the final count over the one written first).
    pub fn head(&self, rows: usize) -> Vec<u8> {
        match self.format {
            TrajectoryFormat::Csv => (self.names.join(",") + "\n").into_bytes(),
            TrajectoryFormat::Npy => self.npy_header(rows),
        }
    }

    /// The `.npy` version 1.0 header: magic, version, the dictionary's
    /// length (u16, little-endian) and the dictionary of a structured dtype
    /// of `<f8` fields named as the columns, shape `(rows,)`, padded with
    /// spaces and a newline to a multiple of 64 bytes (NumPy's format
    /// specification, `numpy.lib.format`).
    fn npy_header(&self, rows: usize) -> Vec<u8> {
        let fields: Vec<String> = self
            .names
            .iter()
            .map(|n| format!("('{n}', '<f8')"))
            .collect();
        let dict = |rows: &str| {
            format!(
                "{{'descr': [{}], 'fortran_order': False, 'shape': ({rows},), }}",
                fields.join(", ")
            )
        };
        // The longest count's length, so that every count fits.
        let longest = 10 + dict(&u64::MAX.to_string()).len() + 1;
        let total = longest.div_ceil(64) * 64;
        let mut text = dict(&rows.to_string());
        while 10 + text.len() + 1 < total {
            text.push(' ');
        }
        text.push('\n');
        let len = u16::try_from(text.len()).expect("an npy header under 64 KB");
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(text.as_bytes());
        out
    }

    /// Bytes reserved per row of the file's body.
    fn row_bytes(&self) -> usize {
        let per_value = match self.format {
            TrajectoryFormat::Csv => CSV_BYTES_PER_VALUE,
            TrajectoryFormat::Npy => 8,
        };
        self.names.len() * per_value
    }
}

/// Encodes whole rows of every column into a trajectory file's body.
struct Encoder {
    layout: TrajectoryLayout,
    format: RowFormatter,
    /// The chosen columns of a block's rows.
    chosen: Vec<f64>,
}

impl Encoder {
    fn new(layout: TrajectoryLayout) -> Self {
        Encoder {
            format: RowFormatter::new(layout.names.len()),
            chosen: Vec::new(),
            layout,
        }
    }

    /// Appends the encoding of `values` (whole rows of every column).
    fn append(&mut self, values: &[f64], out: &mut Vec<u8>) {
        let values = match &self.layout.columns {
            None => values,
            Some(columns) => {
                self.chosen.clear();
                for row in values.chunks_exact(self.layout.width) {
                    self.chosen.extend(columns.iter().map(|&i| row[i]));
                }
                &self.chosen
            }
        };
        match self.layout.format {
            TrajectoryFormat::Csv => self.format.append(values, out),
            TrajectoryFormat::Npy => {
                out.reserve(values.len() * 8);
                for v in values {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
    }
}

/// The trajectory file of a run: its layout, and whole rows encoded into
/// it (a trace's rows in blocks).
pub(crate) fn encode_trace(layout: &TrajectoryLayout, trace: &Trace) -> Vec<u8> {
    let mut out = layout.head(trace.len());
    let mut encoder = Encoder::new(layout.clone());
    let mut block = Vec::with_capacity(BLOCK_ROWS * layout.width);
    let rows: Vec<TraceRow> = trace.rows().collect();
    for chunk in rows.chunks(BLOCK_ROWS) {
        block.clear();
        for row in chunk {
            block.extend_from_slice(row.values());
        }
        encoder.append(&block, &mut out);
    }
    out
}

/// The trajectory as the recording thread writes it.
enum CsvWriter<'a> {
    /// The default CSV, in memory.
    Memory(Vec<u8>),
    /// Not begun yet: the directory and inputs.
    Pending(&'a Path, &'a [&'a Path]),
    File {
        out: OutputDir,
        file: std::fs::File,
        block: Vec<u8>,
    },
    Failed(Error),
}

impl CsvWriter<'_> {
    /// Begins the output directory and the file if not yet begun.
    fn begin(&mut self, layout: &TrajectoryLayout) {
        if let CsvWriter::Pending(dir, inputs) = self {
            *self = match begin_file(dir, inputs, layout) {
                Ok((out, file)) => {
                    // Room for a whole block's text at once: no
                    // reallocations (each a copy into new pages) as it grows.
                    let block = Vec::with_capacity(BLOCK_ROWS * layout.row_bytes());
                    CsvWriter::File { out, file, block }
                }
                Err(e) => CsvWriter::Failed(e),
            };
        }
    }

    /// Encodes whole rows of every column and writes them.
    fn append(&mut self, encoder: &mut Encoder, values: &[f64]) {
        self.begin(&encoder.layout);
        match self {
            CsvWriter::Memory(text) => encoder.append(values, text),
            CsvWriter::File { out, file, block } => {
                block.clear();
                encoder.append(values, block);
                if let Err(e) = file.write_all(block) {
                    *self = CsvWriter::Failed(io_failed(out, &encoder.layout, e));
                }
            }
            CsvWriter::Pending(..) | CsvWriter::Failed(_) => {}
        }
    }

    /// Writes rows encoded already (by the loop's thread).
    fn write_encoded(&mut self, layout: &TrajectoryLayout, encoded: &[u8]) {
        self.begin(layout);
        match self {
            CsvWriter::Memory(text) => text.extend_from_slice(encoded),
            CsvWriter::File { out, file, .. } => {
                if let Err(e) = file.write_all(encoded) {
                    *self = CsvWriter::Failed(io_failed(out, layout, e));
                }
            }
            CsvWriter::Pending(..) | CsvWriter::Failed(_) => {}
        }
    }

    /// Ends the file; a `.npy`'s header is rewritten with the count of
    /// `rows` recorded.
    fn finish(self, encoder: &Encoder, rows: usize) -> RecordedCsv {
        match self {
            CsvWriter::Memory(text) => RecordedCsv::Text(text),
            CsvWriter::Pending(..) => RecordedCsv::Text(encoder.layout.head(0)),
            CsvWriter::File { out, mut file, .. } => {
                if encoder.layout.format == TrajectoryFormat::Npy {
                    use std::io::{Seek as _, SeekFrom};
                    let head = encoder.layout.head(rows);
                    let rewritten = file
                        .seek(SeekFrom::Start(0))
                        .and_then(|_| file.write_all(&head));
                    if let Err(e) = rewritten {
                        return RecordedCsv::Written(Err(io_failed(&out, &encoder.layout, e)));
                    }
                }
                RecordedCsv::Written(Ok(out))
            }
            CsvWriter::Failed(e) => RecordedCsv::Written(Err(e)),
        }
    }
}

/// The error of writing the trajectory file, which is removed.
fn io_failed(out: &OutputDir, layout: &TrajectoryLayout, e: std::io::Error) -> Error {
    let path = out.dir().join(layout.file_name());
    let _ = std::fs::remove_file(&path);
    Error::Io {
        path: path.display().to_string(),
        source: e,
    }
}

/// Begins `armctl run`'s output in `dir` and writes the trajectory file's
/// head (for 0 rows: a `.npy` cut by a kill says no rows).
fn begin_file(
    dir: &Path,
    inputs: &[&Path],
    layout: &TrajectoryLayout,
) -> Result<(OutputDir, std::fs::File)> {
    let owned: Vec<String> = RUN_FILES.iter().map(|s| s.to_string()).collect();
    let out = OutputDir::begin(dir, "run", &owned, inputs)?;
    let mut file = out.create(layout.file_name())?;
    if let Err(e) = file.write_all(&layout.head(0)) {
        return Err(io_failed(&out, layout, e));
    }
    Ok((out, file))
}

/// Runs `run` with a sink for its logged rows (as
/// [`armctl::sim::ArmSimulation::run_into`] takes one) and records those
/// rows on a second thread (see the module documentation): the CSV's text
/// into `csv`, the metrics' accumulator and, if `keep_trace`, the trace.
/// `expected_rows` sizes the buffers (a hint; any number of rows is
/// recorded). Returns what `run` returned and the recording.
pub fn record<R>(
    joints: usize,
    keep_trace: bool,
    expected_rows: usize,
    csv: CsvTarget<'_>,
    run: impl FnOnce(&mut dyn FnMut(&TraceRow)) -> R,
) -> (R, Recording) {
    let width = armctl::sim::column_names(joints).len();
    let block_len = BLOCK_ROWS * width;
    let layout = match csv {
        CsvTarget::Memory => TrajectoryLayout::csv(joints),
        CsvTarget::Run { layout, .. } => layout.clone(),
    };
    let queue = BlockQueue::default();
    std::thread::scope(|scope| {
        // Recorded blocks go back to the loop's thread to be filled again:
        // two or three blocks' memory in all instead of a fresh block (and
        // its first-touch page faults, about 15 a block, on the loop's
        // thread) every BLOCK_ROWS rows.
        let (recycle, recycled) = mpsc::channel::<Vec<f64>>();
        let recorder_layout = layout.clone();
        let queue = &queue;
        let recorder = scope.spawn(move || {
            let mut writer = match csv {
                CsvTarget::Memory => {
                    let mut text = csv_header(joints).into_bytes();
                    text.reserve(expected_rows.saturating_mul(width * CSV_BYTES_PER_VALUE));
                    CsvWriter::Memory(text)
                }
                CsvTarget::Run { dir, inputs, .. } => CsvWriter::Pending(dir, inputs),
            };
            let mut encoder = Encoder::new(recorder_layout);
            let mut recorded = 0;
            let mut accumulator = MetricsAccumulator::new(joints, &MetricSettings::default());
            let mut trace = keep_trace.then(|| Trace::with_capacity(joints, expected_rows));
            let mut measure = |block: &[f64]| {
                for values in block.chunks_exact(width) {
                    let row = TraceRow::from_values(joints, values);
                    accumulator.push(&row);
                    if let Some(trace) = &mut trace {
                        trace.push(&row);
                    }
                }
            };
            while let Some(block) = queue.next() {
                writer.append(&mut encoder, &block);
                recorded += block.len() / width;
                measure(&block);
                // The loop's thread may have ended (its last block); then
                // the block is freed here.
                let _ = recycle.send(block);
            }
            // The last blocks, encoded by the loop's thread, in order.
            for (block, encoded) in queue.helped() {
                writer.write_encoded(&encoder.layout, &encoded);
                recorded += block.len() / width;
                measure(&block);
            }
            (writer.finish(&encoder, recorded), trace, accumulator)
        });
        // Should `run` panic, the queue is closed as it unwinds, so that the
        // recording thread ends and the panic goes on (instead of the scope
        // waiting for the recorder for ever).
        let _closed_on_unwind = CloseOnDrop(queue);
        let mut block = Vec::with_capacity(block_len);
        let mut rows = 0;
        let mut last_time = 0.0;
        let result = run(&mut |row: &TraceRow| {
            block.extend_from_slice(row.values());
            rows += 1;
            last_time = row.t();
            // The first row goes alone, at once: the recording thread
            // begins the output directory (removing an earlier run's
            // files, 0.4-0.7 ms for a 2 MB CSV) while the loop runs the
            // first block's rows, instead of after them.
            if rows == 1 || block.len() >= block_len {
                let mut next = recycled
                    .try_recv()
                    .unwrap_or_else(|_| Vec::with_capacity(block_len));
                next.clear();
                queue.push(std::mem::replace(&mut block, next));
            }
        });
        if !block.is_empty() {
            queue.push(block);
        }
        // The loop has ended: this thread encodes the blocks the recording
        // thread has not reached, from the last one back, while it works
        // forward; it writes them after its own, in order.
        queue.close();
        let recorded_layout = layout.clone();
        let mut helper = Encoder::new(layout);
        let mut helped = 0;
        while let Some((seq, block)) = queue.take_last() {
            let mut encoded = Vec::with_capacity(BLOCK_ROWS * helper.layout.row_bytes());
            helper.append(&block, &mut encoded);
            queue.give(seq, block, encoded);
            helped += 1;
        }
        queue.done_helping();
        let (csv, trace, accumulator) = recorder
            .join()
            .expect("recording a run's rows does not panic");
        (
            result,
            Recording {
                csv,
                trace,
                rows,
                last_time,
                helped_blocks: helped,
                layout: recorded_layout,
                accumulator,
            },
        )
    })
}

/// Closes a [`BlockQueue`] and ends its helping when dropped.
struct CloseOnDrop<'a>(&'a BlockQueue);

impl Drop for CloseOnDrop<'_> {
    fn drop(&mut self) {
        self.0.close();
        self.0.done_helping();
    }
}

/// The blocks between the loop's thread and the recording thread: the
/// loop pushes them in order; the recording thread takes them from the
/// front; once the loop has ended, the loop's thread takes them from the
/// back, encodes them and gives them back with their text.
#[derive(Default)]
struct BlockQueue {
    state: std::sync::Mutex<QueueState>,
    changed: std::sync::Condvar,
}

#[derive(Default)]
struct QueueState {
    /// Blocks not taken yet, with their sequence numbers, in order.
    blocks: std::collections::VecDeque<(usize, Vec<f64>)>,
    pushed: usize,
    /// No more blocks will come.
    closed: bool,
    /// Blocks the loop's thread encoded, and whether it is done.
    helped: Vec<(usize, Vec<f64>, Vec<u8>)>,
    done_helping: bool,
}

impl BlockQueue {
    fn lock(&self) -> std::sync::MutexGuard<'_, QueueState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, block: Vec<f64>) {
        let mut s = self.lock();
        let seq = s.pushed;
        s.pushed += 1;
        s.blocks.push_back((seq, block));
        drop(s);
        self.changed.notify_all();
    }

    fn close(&self) {
        self.lock().closed = true;
        self.changed.notify_all();
    }

    /// The next block in order, waiting for it; `None` once the queue is
    /// closed and empty.
    fn next(&self) -> Option<Vec<f64>> {
        let mut s = self.lock();
        loop {
            if let Some((_, block)) = s.blocks.pop_front() {
                return Some(block);
            }
            if s.closed {
                return None;
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// The last block not taken yet (the queue is closed).
    fn take_last(&self) -> Option<(usize, Vec<f64>)> {
        self.lock().blocks.pop_back()
    }

    fn give(&self, seq: usize, block: Vec<f64>, encoded: Vec<u8>) {
        self.lock().helped.push((seq, block, encoded));
    }

    fn done_helping(&self) {
        self.lock().done_helping = true;
        self.changed.notify_all();
    }

    /// The blocks the loop's thread encoded, in order, once it is done.
    fn helped(&self) -> Vec<(Vec<f64>, Vec<u8>)> {
        let mut s = self.lock();
        while !s.done_helping {
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        let mut helped = std::mem::take(&mut s.helped);
        helped.sort_by_key(|(seq, ..)| *seq);
        helped.into_iter().map(|(_, b, e)| (b, e)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The open loop of `scenarios/basic/open-loop.toml` (the arm falls
    /// from q0 = (0.5, 0.5) under zero torque), `duration` s, a row every
    /// `log_every` samples, diverged past `max_speed`.
    fn open_loop(duration: f64, log_every: usize, max_speed: f64) -> Scenario {
        let text = format!(
            "duration = {duration}\n[plant]\npreset = \"paper\"\nq0 = [0.5, 0.5]\n[friction]\nmodel = \"lugre\"\n[controller]\nkind = \"none\"\n[sim]\nrtol = 1e-8\nlog_every = {log_every}\nmax_speed = {max_speed}\n"
        );
        Scenario::from_toml_str(&text, "open loop").unwrap()
    }

    fn text(csv: &RecordedCsv) -> &[u8] {
        match csv {
            RecordedCsv::Text(text) => text,
            RecordedCsv::Written(w) => panic!("written: {w:?}"),
        }
    }

    #[test]
    fn a_recorded_run_gives_the_bytes_and_metrics_of_its_trace_written_afterwards() {
        // Block boundaries on both sides (fewer rows than a block, two
        // whole blocks plus one row, a diverged run cut short) and a
        // thinned log; in memory and into a run's directory.
        let dir = crate::test_dir::TestDir::absent("record", "bytes");
        for (duration, every, max_speed) in
            [(0.1, 1, 1e3), (0.512, 1, 1e3), (1.3, 3, 1e3), (3.0, 1, 2.0)]
        {
            let s = open_loop(duration, every, max_speed);
            let result = s.assemble().unwrap().run().unwrap();
            assert_eq!(result.completed(), max_speed > 2.0, "{:?}", result.status);
            let mut csv = Vec::new();
            result.trace.write_csv(&mut csv).unwrap();
            let expected = Metrics::of(
                &result.trace,
                result.completed(),
                &MetricSettings::default(),
            );
            let bits = |m: &Metrics| -> Vec<u64> {
                m.columns().iter().map(|(_, v)| v.to_bits()).collect()
            };
            for target in [
                CsvTarget::Memory,
                CsvTarget::Run {
                    dir: &dir,
                    inputs: &[],
                    layout: &TrajectoryLayout::csv(2),
                },
            ] {
                let mut sim = s.assemble().unwrap();
                let keep = matches!(target, CsvTarget::Memory);
                let (run, recording) = record(2, keep, 10, target, |sink| sim.run_into(sink));
                let (status, solver) = run.unwrap();
                assert_eq!((&status, solver), (&result.status, result.solver));
                let written = match &recording.csv {
                    RecordedCsv::Text(text) => text.clone(),
                    RecordedCsv::Written(out) => {
                        assert_eq!(out.as_ref().unwrap().dir(), dir.as_path());
                        std::fs::read(dir.join("trajectory.csv")).unwrap()
                    }
                };
                assert!(written == csv, "{duration} s, every {every}, {target:?}");
                assert_eq!(recording.rows, result.trace.len());
                assert_eq!(recording.last_time, result.trace.last_time());
                // Bit for bit (NaN is no value's equal).
                let trace_bits = |t: &Trace| -> Vec<u64> {
                    t.rows()
                        .flat_map(|r| r.values().iter().map(|v| v.to_bits()))
                        .collect()
                };
                assert_eq!(
                    recording.trace.as_ref().map(trace_bits),
                    keep.then(|| trace_bits(&result.trace))
                );
                let got = recording.metrics(result.completed());
                assert_eq!(bits(&got), bits(&expected));
            }
        }
    }

    #[test]
    fn the_row_formatter_writes_the_bytes_of_append_csv_rows() {
        // Columns that repeat the row before, repeat an earlier column in
        // some rows and not others, alias in the first row only, signed
        // zeros, NaNs with other payloads, infinities; cut into calls of
        // 1, 2, 7 and 64 rows (the first row of each formatted whole).
        let joints = 2;
        let width = armctl::sim::column_names(joints).len();
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut values = Vec::new();
        for r in 0..200 {
            let mut row = vec![0.0; width];
            for (j, x) in row.iter_mut().enumerate() {
                let pick = next() % 8;
                *x = match (j % 6, pick) {
                    (_, 0) => f64::from_bits(next()),
                    (1, _) => 0.5,
                    (2, _) if r % 3 == 0 => -0.0,
                    (2, _) => 0.0,
                    (3, _) => f64::from_bits(0x7ff8_0000_0000_0000 | (next() & 0xff)),
                    (4, 1) => f64::INFINITY,
                    (4, 2) => f64::NEG_INFINITY,
                    _ => (next() % 1000) as f64 * 1e-3 - 0.5,
                };
            }
            // Column 11 (q_meas1) is column 1 (q1) in most rows.
            if r % 5 != 4 {
                row[11] = row[1];
            }
            // Column 20 is column 19 in the first row only.
            if r == 0 {
                row[20] = row[19];
            }
            values.extend(row);
        }
        let mut expected = Vec::new();
        armctl::sim::append_csv_rows(joints, &values, &mut expected);
        for rows_per_call in [1, 2, 7, 64, 200] {
            let mut format = RowFormatter::new(width);
            let mut got = Vec::new();
            for call in values.chunks(rows_per_call * width) {
                format.append(call, &mut got);
            }
            assert!(got == expected, "{rows_per_call} rows a call");
            // As the file writer uses it: the text cleared between calls.
            let mut format = RowFormatter::new(width);
            let mut joined = Vec::new();
            let mut block = Vec::new();
            for call in values.chunks(rows_per_call * width) {
                block.clear();
                format.append(call, &mut block);
                joined.extend_from_slice(&block);
            }
            assert!(joined == expected, "{rows_per_call} rows a call, cleared");
        }
    }

    /// A `.npy` file of a one-dimensional array of `<f8` records, read
    /// independently of the writer: (field names, rows of values).
    fn read_npy(bytes: &[u8]) -> (Vec<String>, Vec<Vec<f64>>) {
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0, "the data aligned to 64 bytes");
        let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
        assert!(header.ends_with('\n'));
        let descr = header
            .split("'descr': [")
            .nth(1)
            .unwrap()
            .split(']')
            .next()
            .unwrap();
        let names: Vec<String> = descr
            .split("), ")
            .map(|f| {
                let mut parts = f.trim_matches(|c| c == '(' || c == ')').split(", ");
                let name = parts.next().unwrap().trim_matches('\'').to_string();
                assert_eq!(parts.next(), Some("'<f8'"));
                name
            })
            .collect();
        assert!(header.contains("'fortran_order': False"));
        let shape = header.split("'shape': (").nth(1).unwrap();
        let rows: usize = shape.split(',').next().unwrap().parse().unwrap();
        let body = &bytes[10 + len..];
        assert_eq!(body.len(), rows * names.len() * 8, "{header}");
        let values: Vec<f64> = body
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        let rows = values.chunks(names.len()).map(<[f64]>::to_vec).collect();
        (names, rows)
    }

    /// The CSV's header and its values read back (each the bits written).
    fn read_csv(text: &[u8]) -> (Vec<String>, Vec<Vec<f64>>) {
        let text = std::str::from_utf8(text).unwrap();
        let mut lines = text.lines();
        let names = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        (names, rows)
    }

    fn layout_of(base: &Scenario, output: &str) -> (Scenario, TrajectoryLayout) {
        let mut text = base.to_toml();
        text.push_str(output);
        let s = Scenario::from_toml_str(&text, "with [output]").unwrap();
        let layout = TrajectoryLayout::of(&s).unwrap();
        (s, layout)
    }

    #[test]
    fn a_recorded_npy_or_chosen_columns_hold_the_csvs_values_bit_for_bit() {
        let dir = crate::test_dir::TestDir::absent("record", "npy");
        let bits = |rows: &[Vec<f64>]| -> Vec<Vec<u64>> {
            rows.iter()
                .map(|r| r.iter().map(|v| v.to_bits()).collect())
                .collect()
        };
        // Whole blocks and a part, and a run diverged at max_speed.
        for (duration, max_speed) in [(0.6, 1e3), (3.0, 2.0)] {
            let base = open_loop(duration, 1, max_speed);
            let result = base.assemble().unwrap().run().unwrap();
            let mut csv = Vec::new();
            result.trace.write_csv(&mut csv).unwrap();
            let (all_names, all_rows) = read_csv(&csv);
            // Every column, some out of order, one.
            for (output, names) in [
                ("[output]\ntrajectory = \"npy\"\n", all_names.clone()),
                (
                    "[output]\ntrajectory = \"npy\"\ncolumns = [\"energy\", \"t\", \"q_meas2\", \"sigma\"]\n",
                    vec!["energy".into(), "t".into(), "q_meas2".into(), "sigma".into()],
                ),
                (
                    "[output]\ncolumns = [\"t\", \"v_meas1\", \"q1\", \"q_meas1\"]\n",
                    vec!["t".into(), "v_meas1".into(), "q1".into(), "q_meas1".into()],
                ),
                ("[output]\ntrajectory = \"npy\"\ncolumns = [\"q2\"]\n", vec!["q2".into()]),
            ] {
                let (s, layout) = layout_of(&base, output);
                let expected: Vec<Vec<f64>> = all_rows
                    .iter()
                    .map(|r| {
                        names
                            .iter()
                            .map(|n| r[all_names.iter().position(|a| a == n).unwrap()])
                            .collect()
                    })
                    .collect();
                let mut sim = s.assemble().unwrap();
                let target = CsvTarget::Run {
                    dir: &dir,
                    inputs: &[],
                    layout: &layout,
                };
                let (run, recording) = record(2, false, 10, target, |sink| sim.run_into(sink));
                run.unwrap();
                let out = match recording.csv {
                    RecordedCsv::Written(out) => out.unwrap(),
                    other => panic!("{other:?}"),
                };
                let bytes = std::fs::read(dir.join(layout.file_name())).unwrap();
                let (got_names, got_rows) = if layout.format == TrajectoryFormat::Npy {
                    read_npy(&bytes)
                } else {
                    read_csv(&bytes)
                };
                assert_eq!(got_names, names, "{output}");
                assert_eq!(got_rows.len(), result.trace.len(), "{output}");
                assert_eq!(bits(&got_rows), bits(&expected), "{output}");
                // The trajectory written afterwards from the trace is the
                // same bytes.
                assert!(encode_trace(&layout, &result.trace) == bytes, "{output}");
                drop(out);
            }
        }
    }

    #[test]
    fn a_run_recorded_in_memory_is_written_as_its_scenarios_output_asks_or_refused() {
        // In memory `record` encodes the default CSV; a scenario whose
        // [output] asks for another layout gets its file encoded again
        // from the kept trace, and without a trace an error, never the
        // default CSV under the .npy's name.
        let base = open_loop(0.3, 1, 1e3);
        let (s, layout) = layout_of(
            &base,
            "[output]\ntrajectory = \"npy\"\ncolumns = [\"t\", \"q2\"]\n",
        );
        let expected = encode_trace(&layout, &s.assemble().unwrap().run().unwrap().trace);
        for keep_trace in [true, false] {
            let dir = crate::test_dir::TestDir::absent("record", "memory-layout");
            let mut sim = s.assemble().unwrap();
            let (run, recording) = record(2, keep_trace, 10, CsvTarget::Memory, |sink| {
                sim.run_into(sink)
            });
            let (status, solver) = run.unwrap();
            assert_eq!(recording.layout(), &TrajectoryLayout::csv(2));
            let written = crate::write_recorded_run(&dir, &s, (&status, &solver), recording, &[]);
            if keep_trace {
                written.unwrap();
                assert!(std::fs::read(dir.join("trajectory.npy")).unwrap() == expected);
                assert!(!dir.join("trajectory.csv").exists());
            } else {
                let e = written.unwrap_err().to_string();
                assert!(e.contains("output") && e.contains("trace"), "{e}");
                assert!(!dir.join("trajectory.npy").exists());
            }
        }
    }

    #[test]
    fn blocks_the_loops_thread_encodes_after_its_loop_are_written_in_order() {
        // Rows pushed far faster than they are formatted (no simulation
        // between them), so that the recording thread lags and the loop's
        // thread encodes the last blocks; the bytes and the metrics are
        // those of the rows written afterwards, whoever encoded what.
        let joints = 2;
        let width = armctl::sim::column_names(joints).len();
        let rows = 20 * BLOCK_ROWS + 17;
        let values: Vec<f64> = (0..rows * width)
            .map(|i| {
                let (r, j) = (i / width, i % width);
                match j % 4 {
                    0 => r as f64 * 1e-3,
                    1 => (r as f64).sin() / (j + 1) as f64,
                    2 => f64::NAN,
                    _ => 0.25,
                }
            })
            .collect();
        let mut trace = Trace::with_capacity(joints, rows);
        for row in values.chunks_exact(width) {
            trace.push(&TraceRow::from_values(joints, row));
        }
        let mut csv = Vec::new();
        trace.write_csv(&mut csv).unwrap();
        let expected = Metrics::of(&trace, true, &MetricSettings::default());
        let bits =
            |m: &Metrics| -> Vec<u64> { m.columns().iter().map(|(_, v)| v.to_bits()).collect() };
        let dir = crate::test_dir::TestDir::absent("record", "helped");
        let npy = TrajectoryLayout {
            format: TrajectoryFormat::Npy,
            ..TrajectoryLayout::csv(joints)
        };
        let mut helped = 0;
        for attempt in 0..20 {
            let feed = |sink: &mut dyn FnMut(&TraceRow)| {
                for row in values.chunks_exact(width) {
                    sink(&TraceRow::from_values(joints, row));
                }
            };
            let ((), recording) = record(joints, true, 0, CsvTarget::Memory, feed);
            assert!(text(&recording.csv) == csv, "attempt {attempt}");
            assert_eq!(bits(&recording.metrics(true)), bits(&expected));
            assert_eq!(recording.trace.unwrap().len(), rows);
            helped += recording.helped_blocks;
            let target = CsvTarget::Run {
                dir: &dir,
                inputs: &[],
                layout: &npy,
            };
            let ((), recording) = record(joints, false, 0, target, feed);
            let (_, got) = read_npy(&std::fs::read(dir.join("trajectory.npy")).unwrap());
            let got: Vec<f64> = got.concat();
            assert_eq!(got.len(), values.len());
            assert!(got
                .iter()
                .zip(&values)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
            helped += recording.helped_blocks;
            if helped > 0 && attempt >= 2 {
                break;
            }
        }
        assert!(helped > 0, "the loop's thread never encoded a block");
    }

    #[test]
    fn a_loop_that_panics_ends_the_recording_and_the_panic_goes_on() {
        let caught = std::panic::catch_unwind(|| {
            record(2, false, 0, CsvTarget::Memory, |sink| {
                let s = open_loop(0.01, 1, 1e3);
                let mut sim = s.assemble().unwrap();
                sim.run_into(sink).unwrap();
                panic!("the loop failed");
            })
        });
        let message = caught.unwrap_err();
        assert_eq!(message.downcast_ref::<&str>(), Some(&"the loop failed"));
    }

    #[test]
    fn the_npy_header_keeps_its_length_for_every_count() {
        let layout = TrajectoryLayout {
            format: TrajectoryFormat::Npy,
            ..TrajectoryLayout::csv(7)
        };
        let first = layout.head(0);
        for rows in [1, 5001, 2_000_001, usize::MAX] {
            let head = layout.head(rows);
            assert_eq!(head.len(), first.len());
            let text = String::from_utf8_lossy(&head);
            assert!(text.contains(&format!("'shape': ({rows},)")), "{text}");
        }
        assert_eq!(first.len() % 64, 0);
    }

    #[test]
    fn no_rows_touch_no_directory_and_the_trace_is_kept_only_when_asked() {
        let dir = crate::test_dir::TestDir::absent("record", "no-rows");
        let layout = TrajectoryLayout::csv(3);
        let target = CsvTarget::Run {
            dir: &dir,
            inputs: &[],
            layout: &layout,
        };
        let ((), recording) = record(3, false, 0, target, |_| {});
        assert_eq!(text(&recording.csv), csv_header(3).as_bytes());
        assert!(!dir.exists());
        assert_eq!((recording.rows, recording.last_time), (0, 0.0));
        assert!(recording.trace.is_none());
        let ((), kept) = record(2, true, 0, CsvTarget::Memory, |_| {});
        assert!(kept.trace.unwrap().is_empty());
    }

    #[test]
    fn a_directory_that_cannot_be_begun_is_the_recordings_error() {
        // A file where the directory should be.
        let file = crate::test_dir::TestDir::absent("record", "a-file");
        std::fs::write(&file, "not a directory").unwrap();
        let s = open_loop(0.01, 1, 1e3);
        let mut sim = s.assemble().unwrap();
        let layout = TrajectoryLayout::csv(2);
        let target = CsvTarget::Run {
            dir: &file,
            inputs: &[],
            layout: &layout,
        };
        let (run, recording) = record(2, false, 0, target, |sink| sim.run_into(sink));
        run.unwrap();
        match recording.csv {
            RecordedCsv::Written(Err(e)) => {
                assert!(e.to_string().contains("a-file"), "{e}")
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(recording.rows, 11);
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a directory");
        let _ = std::fs::remove_file(file.path());
    }
}

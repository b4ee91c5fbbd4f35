//! Reading Redis replies: the stream entries of `XREADGROUP` and `XAUTOCLAIM`, a value as text.

use redis::Value;

/// One entry of the job stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StreamEntry {
    /// The stream's id of the entry (`<ms>-<seq>`).
    pub entry_id: String,
    /// The job it queues.
    pub job_id: String,
}

/// The entries of an `XREADGROUP` or `XAUTOCLAIM` reply, whatever its nesting: an entry is
/// `[id, [field, value, ...]]` with only strings in its field list (a reply's `[stream, [entry,
/// ...]]` has the same shape one level up, but its second element holds arrays).
pub fn entries(v: &Value, out: &mut Vec<StreamEntry>) {
    let Value::Array(items) = v else { return };
    if let [Value::BulkString(eid), Value::Array(fields)] = items.as_slice()
        && fields.iter().all(|f| matches!(f, Value::BulkString(_)))
    {
        for pair in fields.chunks(2) {
            if let [Value::BulkString(k), Value::BulkString(val)] = pair
                && k == b"id"
            {
                out.push(StreamEntry {
                    entry_id: String::from_utf8_lossy(eid).into_owned(),
                    job_id: String::from_utf8_lossy(val).into_owned(),
                });
            }
        }
        return;
    }
    for i in items {
        entries(i, out);
    }
}

/// A string, status or integer reply as text.
pub fn text(v: &Value) -> Option<String> {
    match v {
        Value::BulkString(b) => Some(String::from_utf8_lossy(b).into_owned()),
        Value::SimpleString(s) => Some(s.clone()),
        Value::Int(i) => Some(i.to_string()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(entry_id: &str, job_id: &str) -> StreamEntry {
        StreamEntry {
            entry_id: entry_id.into(),
            job_id: job_id.into(),
        }
    }

    #[test]
    fn entries_are_found_in_read_and_claim_replies() {
        let b = |s: &str| Value::BulkString(s.as_bytes().to_vec());
        let one = Value::Array(vec![b("1-0"), Value::Array(vec![b("id"), b("abc")])]);
        // XREADGROUP: [[stream, [entry]]]
        let read = Value::Array(vec![Value::Array(vec![
            b("quayplan:queue"),
            Value::Array(vec![one.clone()]),
        ])]);
        let mut out = Vec::new();
        entries(&read, &mut out);
        assert_eq!(out, vec![entry("1-0", "abc")]);
        // XAUTOCLAIM's list part: [entry]
        out.clear();
        entries(&Value::Array(vec![one]), &mut out);
        assert_eq!(out.len(), 1);
        out.clear();
        entries(&Value::Nil, &mut out);
        assert!(out.is_empty());
        // An XAUTOCLAIM reply: [cursor, [entries], [deleted ids]].
        let two = Value::Array(vec![
            b("0-0"),
            Value::Array(vec![
                Value::Array(vec![b("2-0"), Value::Array(vec![b("id"), b("x")])]),
                Value::Array(vec![b("3-0"), Value::Array(vec![b("id"), b("y")])]),
            ]),
            Value::Array(vec![]),
        ]);
        entries(&two, &mut out);
        assert_eq!(out, vec![entry("2-0", "x"), entry("3-0", "y")]);
    }
}

#!/usr/bin/env python3
"""Independent check of a trajx-rs MCAP log with the PyPI `mcap` package.

Reads the file through mcap's indexed reader (summary, chunk indexes) with a JSON decoder
factory, validates every decoded message against its channel's JSON Schema (jsonschema, the
draft the schema declares, 2020-12 otherwise), and writes:

- to OUT_JSONL, one line per message: topic, sequence, log_time, publish_time, message;
- to stdout, one JSON object: counts per topic (from the messages and from the summary's
  statistics), metadata records, attachments, schema errors.

Exit status 1 when any message is invalid or the counts disagree.

usage: check_mcap.py LOG.mcap OUT_JSONL
"""

import json
import sys

import jsonschema
from mcap.decoder import DecoderFactory
from mcap.reader import make_reader


class JsonDecoderFactory(DecoderFactory):
    def decoder_for(self, message_encoding, schema):
        if message_encoding != "json":
            return None
        return lambda data: json.loads(data)


def main():
    path, out_path = sys.argv[1], sys.argv[2]
    validators = {}
    counts = {}
    errors = []
    with open(path, "rb") as f, open(out_path, "w") as out:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            log_time_order=False
        ):
            if schema.encoding != "jsonschema":
                errors.append(f"{channel.topic}: schema encoding {schema.encoding}")
                continue
            v = validators.get(schema.id)
            if v is None:
                s = json.loads(schema.data)
                cls = jsonschema.validators.validator_for(s, default=jsonschema.Draft202012Validator)
                cls.check_schema(s)
                v = cls(s)
                validators[schema.id] = v
            for e in v.iter_errors(decoded):
                if len(errors) < 50:
                    errors.append(f"{channel.topic} seq {message.sequence}: {e.message} at {list(e.absolute_path)}")
                else:
                    break
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            out.write(
                json.dumps(
                    {
                        "topic": channel.topic,
                        "sequence": message.sequence,
                        "log_time": message.log_time,
                        "publish_time": message.publish_time,
                        "message": decoded,
                    }
                )
                + "\n"
            )
        stats = {}
        if summary is not None and summary.statistics is not None:
            for cid, n in summary.statistics.channel_message_counts.items():
                stats[summary.channels[cid].topic] = n
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = [
            {"name": a.name, "media_type": a.media_type, "bytes": len(a.data)}
            for a in reader.iter_attachments()
        ]
    report = {
        "counts": counts,
        "summary_counts": stats,
        "metadata": metadata,
        "attachments": attachments,
        "errors": errors,
    }
    print(json.dumps(report))
    ok = not errors and counts == {k: v for k, v in stats.items() if v > 0}
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()

"""Decoding what Foxglove would decode, as Foxglove does: protobuf messages from the schema that came with
their channel (a serialized FileDescriptorSet), never from doanet's own code."""

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def protobuf_class(schema_name: str, schema_data: bytes) -> Any:
    """The message class ``schema_name`` (e.g. ``foxglove.SceneUpdate``) built from a FileDescriptorSet."""
    files = {f.name: f for f in descriptor_pb2.FileDescriptorSet.FromString(schema_data).file}
    pool = descriptor_pool.DescriptorPool()
    added: set[str] = set()

    def _add(name: str) -> None:  # dependencies first
        if name in added:
            return
        for dep in files[name].dependency:
            _add(dep)
        pool.Add(files[name])
        added.add(name)

    for name in files:
        _add(name)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))

# The shared directory of a sweep: every shard Pod writes its runs into /sweep/shards/I and the
# merge Pod reads them all, possibly from other nodes at the same time, hence ReadWriteMany (NFS,
# CephFS, EFS, Azure Files, ...: a storage class that offers it; set storageClassName to it).
# The Pods run as the image's user `notereach` (not root): the volume must be writable by it
# (a pod securityContext fsGroup of that user's gid, where the storage honours fsGroup). Not
# tried on a cluster: none exists where this was written.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: notereach-sweep
  labels:
    app.kubernetes.io/name: notereach
    app.kubernetes.io/component: sweep
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client
  resources:
    requests:
      storage: 2Gi
